"""Everything that talks to Spot: parsing formulas, proposition lists, reading ``twa_graph`` edges."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import spot
from spot import buddy

from ..errors import LTLSyntaxError, UnknownPropositionError
from ._omega import Alphabet, OmegaAutomaton
from .ldgba import MAX_PROPOSITIONS, too_many_propositions

__all__ = ["parse_formula", "formula_aps", "resolve_aps", "check_aps", "read_twa", "bdd_letters", "mark_bits"]


def parse_formula(formula: str | spot.formula) -> spot.formula:
    """Parse an LTL formula (Spot syntax, UTF-8 operators too); syntax errors become :class:`LTLSyntaxError`."""
    if isinstance(formula, spot.formula):
        return formula
    if not isinstance(formula, str):
        raise LTLSyntaxError(f"an LTL formula must be a string, got {type(formula).__name__} {formula!r}.")
    try:
        return spot.formula(formula)
    except SyntaxError as err:
        raise LTLSyntaxError(_syntax_message(formula, str(err))) from None


def _syntax_message(formula: str, spot_message: str) -> str:
    """Spot reports ``>>> formula`` / caret line / reason blocks; keep them, indented under our own line."""
    lines = [f"cannot parse the LTL formula {formula!r}:"]
    for line in spot_message.strip("\n").splitlines():
        if line.startswith(">>> "):
            lines.append("    " + line[4:])
        elif line.strip():
            lines.append(line if line.startswith("    ") else "    " + line)
        else:
            lines.append("")
    lines.append("Spot syntax: G F X U R W M, ! & | -> <-> xor, or □ ◇ ○ ¬ ∧ ∨; true/false; parentheses.")
    return "\n".join(lines)


def formula_aps(formula: spot.formula) -> list[str]:
    """Names of the atomic propositions of a formula, sorted."""
    return sorted(p.ap_name() for p in spot.atomic_prop_collect(formula))


def check_aps(aps: Sequence[str], what: str = "aps") -> tuple[str, ...]:
    """Validate a proposition list (strings, no duplicates, at most 16) and return it as a tuple."""
    if isinstance(aps, str):
        raise UnknownPropositionError(
            f"{what} must be a sequence of proposition names, got the string {aps!r}; write [{aps!r}] for one name."
        )
    aps = tuple(aps)
    bad = [p for p in aps if not isinstance(p, str) or not p]
    if bad:
        raise UnknownPropositionError(f"{what} must hold non-empty strings, got {bad!r} in {list(aps)}.")
    dup = sorted({p for p in aps if aps.count(p) > 1})
    if dup:
        raise UnknownPropositionError(f"{what} lists {dup} more than once; give each proposition once.")
    if len(aps) > MAX_PROPOSITIONS:
        raise too_many_propositions(aps)
    return aps


def resolve_aps(used: Sequence[str], aps: Sequence[str] | None, source: str) -> tuple[str, ...]:
    """The proposition order of an automaton: ``aps`` if given (a superset of ``used``), else ``sorted(used)``."""
    if aps is None:
        return check_aps(sorted(used), what=f"the propositions of {source}")
    aps = check_aps(aps)
    missing = sorted(set(used) - set(aps))
    if missing:
        raise UnknownPropositionError(
            f"{source} uses {missing}, which {'is' if len(missing) == 1 else 'are'} missing from aps={list(aps)}; "
            f"add {'it' if len(missing) == 1 else 'them'} to aps (or leave aps=None to use {sorted(used)})."
        )
    return aps


def bdd_letters(cond: buddy.bdd, var_bit: dict[int, int], num_aps: int, memo: dict[int, np.ndarray]) -> np.ndarray:
    """The letters (bitmasks over ``num_aps`` propositions) a BDD accepts, as a sorted int array.

    ``var_bit`` maps BDD variable numbers to proposition bit positions. The work is proportional to the
    number of letters returned (one cube per path of the BDD), not to ``2**num_aps``.
    """
    key = cond.id()
    if key not in memo:
        cubes: list[tuple[int, int]] = []
        stack = [(cond, 0, 0)]  # (node, fixed bits, their values)
        while stack:
            node, fixed, value = stack.pop()
            if node == buddy.bddfalse:
                continue
            if node == buddy.bddtrue:
                cubes.append((fixed, value))
                continue
            bit = 1 << var_bit[buddy.bdd_var(node)]
            stack.append((buddy.bdd_low(node), fixed | bit, value))
            stack.append((buddy.bdd_high(node), fixed | bit, value | bit))
        parts = []
        for fixed, value in cubes:
            free = np.array([1 << i for i in range(num_aps) if not fixed >> i & 1], np.int64)
            choices = (np.arange(1 << free.size, dtype=np.int64)[:, None] >> np.arange(free.size)) & 1
            parts.append(value + choices @ free)  # every setting of the free propositions
        memo[key] = np.sort(np.concatenate(parts)) if parts else np.zeros(0, np.int64)
    return memo[key]


def mark_bits(mark: spot.mark_t) -> int:
    """A Spot acceptance mark as an int bitmask."""
    return sum(1 << s for s in mark.sets())


def _alphabet(aps: tuple[str, ...], num_states: int, edges: list) -> Alphabet:
    """The coarsest letter classes such that every state reads all letters of a class the same way."""
    num_letters = 2 ** len(aps)
    by_state: list[list[tuple[int, int]]] = [[] for _ in range(num_states)]
    for k, (src, _, letters, _) in enumerate(edges):
        by_state[src].append((k, letters))
    classes = np.zeros(num_letters, np.int64)
    for state_edges in by_state:
        if not state_edges:
            continue
        # How this state reads each letter: the set of its edges taking it, as a small integer.
        reading = np.zeros(num_letters, np.int64)
        if sum(len(x) for _, x in state_edges) == len(np.unique(np.concatenate([x for _, x in state_edges]))):
            for j, (_, letters) in enumerate(state_edges):  # disjoint guards: the edge number is enough
                reading[letters] = j + 1
        else:
            for _, letters in state_edges:  # overlapping guards: refine by one edge at a time
                taken = np.zeros(num_letters, np.int64)
                taken[letters] = 1
                _, reading = np.unique(reading * 2 + taken, return_inverse=True)
        _, classes = np.unique(classes * (int(reading.max()) + 1) + reading, return_inverse=True)
        classes = classes.ravel()
    return Alphabet.from_classes(aps, classes)


def read_twa(aut: spot.twa_graph, aps: Sequence[str]) -> OmegaAutomaton:
    """Copy a Spot automaton into an explicit :class:`OmegaAutomaton` over letter classes.

    Every proposition of ``aut`` must be in ``aps`` (checked by the caller). Acceptance ``t`` becomes one set
    marked on every edge, acceptance ``f`` an automaton without accepting run; any other acceptance is kept
    as its disjunctive normal form.
    """
    aps = tuple(aps)
    bdict = aut.get_dict()
    var_bit = {bdict.varnum(p): aps.index(p.ap_name()) for p in aut.ap()}
    memo: dict[int, np.ndarray] = {}
    mark_memo: dict[str, int] = {}
    edges = []
    for e in aut.edges():
        key = str(e.acc)
        if key not in mark_memo:
            mark_memo[key] = mark_bits(e.acc)
        edges.append((e.src, e.dst, bdd_letters(e.cond, var_bit, len(aps), memo), mark_memo[key]))
    alphabet = _alphabet(aps, aut.num_states(), edges)

    acc = aut.get_acceptance()
    num_sets = aut.num_sets()
    if acc.is_t():
        disjuncts, num_sets, all_marks = [(0, 1)], 1, 1
    elif acc.is_f():
        disjuncts, all_marks = [], 0
    else:
        disjuncts = []
        for d in acc.to_dnf().top_disjuncts():
            inf, fin = d.used_inf_fin_sets()
            disjuncts.append((mark_bits(fin), mark_bits(inf)))
        all_marks = 0
    # Rows start as one shared empty tuple: a list per (state, class) made the garbage collector scan the
    # whole heap several times on automata with a few hundred states and letter classes.
    succ: list[list[tuple[tuple[int, int], ...]]] = [[()] * alphabet.num_classes for _ in range(aut.num_states())]
    if edges:
        # The letter classes of every edge at once: (edge, class) pairs, each once.
        edge_of = np.repeat(np.arange(len(edges)), [len(e[2]) for e in edges])
        pairs = np.unique(edge_of * alphabet.num_classes + alphabet.letter_class[np.concatenate([e[2] for e in edges])])
        shared = set()  # (state, class) read by more than one edge
        for k, c in zip((pairs // alphabet.num_classes).tolist(), (pairs % alphabet.num_classes).tolist(), strict=True):
            src, dst, _, marks = edges[k]
            if succ[src][c]:
                shared.add((src, c))
            succ[src][c] = succ[src][c] + ((dst, marks | all_marks),)
        for src, c in shared:
            succ[src][c] = tuple(sorted(set(succ[src][c])))
    return OmegaAutomaton(
        alphabet=alphabet,
        initial=aut.get_init_state_number(),
        succ=succ,
        num_sets=max(num_sets, 1),
        acceptance=tuple(disjuncts),
    )
