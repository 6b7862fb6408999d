"""LTL / Spot automaton -> LDGBA: ask Spot for a few automata, make each limit-deterministic, keep the smallest.

Order of the attempts: Spot's transition-based generalized Büchi automaton with a preference for
determinism. Deterministic: done, no ε-jumps. Semi-deterministic: ε-jumps straight from its initial states
(kept when certified good for MDPs) and the subset construction.
Otherwise: breakpoint semi-determinisation. Then, for formulas, the master-theorem construction
(:mod:`._master`) when the best so far is a product of trackers; then Spot's deterministic Emerson–Lei
automaton (an ε-jump per winning disjunct), with Spot told to give up determinising beyond the size that
could still win. Spot translates at its ``medium`` level (on Owl's corpus as small as ``high`` in total,
and faster), each translation once per formula. Spot's smallest (nondeterministic) generalized Büchi
automaton never gave a smaller result on Owl's corpus and costs one more translation, so it is not tried;
neither is its deterministic parity automaton (see :func:`_more_candidates`). Each result is trimmed and
merged; a construction stops early once it is far larger than the best so far; the results that may still
win get the ε-jump reductions of :mod:`._jumps`, which rest on exact language inclusion between
deterministic states (:mod:`._inclusion`), and jumps wherever Spot shows that an initial-part state
includes a target's language (:mod:`._included_jumps`, within one allowance of complement states per
translation; kept when certified), and then language-equivalent deterministic-part states are merged
wherever every state keeps its language (:mod:`._merge`; kept when certified), and jumps from a state that
loops on every letter are postponed past targets that only wait a letter (:func:`._jumps.postpone_jumps`). A
conjunction with a
disjunction of safety formulas among its conjuncts is also distributed over it and translated as the union of
the disjuncts' LDGBAs (:mod:`._union`). Last, for a formula with a
small deterministic Büchi automaton, Spot's SAT-based minimiser looks for a smaller one
(:mod:`._minimal_dba`): it finds automata that no merging of states gives.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator

import spot

from ._budget import Budget
from ._gfm import gfm_certificate
from ._included_jumps import Allowance, add_included_jumps
from ._inclusion import det_part_inclusion
from ._jumps import absorb_into_jump_targets, add_covered_jumps, drop_dominated_jumps, postpone_jumps
from ._master import from_master_theorem
from ._merge import distinct_languages, merge_equivalent_states
from ._minimal_dba import minimal_dba
from ._omega import OmegaAutomaton
from ._semidet import (
    deterministic_part,
    from_breakpoint,
    from_deterministic,
    from_deterministic_emerson_lei,
    from_semi_deterministic,
    from_semi_deterministic_jumps,
)
from ._spot import read_twa
from ._tables import ClassTables, TooLarge, merge_letter_classes, only_sink, reduce_tables
from ._union import disjunct_splits, union_tables

__all__ = ["ldgba_tables_from_twa", "ldgba_tables_from_formula"]

#: A construction may grow to this many times the best size so far before it is abandoned (reduction
#: rarely shrinks an automaton by more).
_GROWTH = 4
_MIN_LIMIT = 64
#: The master-theorem construction reads letters one at a time, so it is held to a tighter limit.
_MASTER_GROWTH = 2
#: Constructions whose results are good for MDPs by their proof (the certificate of ``_gfm`` is too weak).
_PROVED = ("breakpoint", "master")
#: Results up to this many times the size of the best one get the jump reductions (which may reorder them).
_SHRINK_RANGE = 2
#: The master-theorem construction is tried when the best result so far has at least this many states: it
#: replaces products of trackers, and on Owl's corpus it never improved a smaller automaton.
_MASTER_FROM = 6


def _constructions(aut: OmegaAutomaton) -> Iterator[tuple[str, Callable[[int | None], ClassTables | None]]]:
    """``(name, build(limit))`` for the constructions that fit the shape of ``aut``, cheapest first.

    The ε-jumps-from-initial-states construction comes before the subset construction even where it is not
    the smallest in the end (on Owl's corpus, never for a formula): its result bounds the subset construction,
    which otherwise explores hundreds of subsets on ``FGa | FGb | ... | FGi``.
    """
    if not aut.acceptance:
        return
    if all(aut.is_deterministic_state(q) for q in range(aut.num_states)):
        if aut.is_generalized_buchi:
            yield "deterministic", lambda limit: from_deterministic(aut, limit)
        else:
            yield "emerson-lei", lambda limit: from_deterministic_emerson_lei(aut, limit)
        return
    if not aut.is_generalized_buchi:
        return
    if deterministic_part(aut, aut.useful_states().tolist()) is not None:
        yield "jumps", lambda limit: from_semi_deterministic_jumps(aut, limit)
        yield "subset", lambda limit: from_semi_deterministic(aut, limit)
    else:
        yield "breakpoint", lambda limit: from_breakpoint(aut, limit=limit)


def _rank(t: ClassTables) -> tuple[int, int, int]:
    """Smaller is better: states without the sink, then ε-jumps, then acceptance sets."""
    return (t.size(), sum(len(e) for e in t.eps), t.num_sets)


def _shrink(t: ClassTables, allowance: Allowance) -> ClassTables:
    """Postpone jumps past one-successor targets; drop dominated jumps; add covered jumps, merge what became equal
    and drop again; absorb initial-part states into equivalent jump targets (each step kept if smaller; a result
    of :func:`add_included_jumps` only if certified good for MDPs)."""
    best = t
    included = functools.partial(add_included_jumps, allowance=allowance)
    for step in (postpone_jumps, drop_dominated_jumps, add_covered_jumps, included, absorb_into_jump_targets):
        candidate = step(best)
        if candidate is best or (candidate.delta is best.delta and candidate.eps == best.eps):
            continue
        candidate = reduce_tables(candidate)
        dropped = drop_dominated_jumps(candidate)
        if dropped.eps != candidate.eps:
            candidate = reduce_tables(dropped)
        if _rank(candidate) < _rank(best) and (step is not included or _certified(candidate)):
            best = candidate
    return best


def _certified(t: ClassTables) -> bool:
    if not any(t.eps):
        return True
    incl = det_part_inclusion(t)
    return gfm_certificate(t.delta, t.marks, t.eps, t.det, t.initial, t.sink(), includes=lambda d, e: incl[d, e])


def _best(
    make: Callable[..., spot.twa_graph],
    aps: tuple[str, ...],
    given: spot.twa_graph | None = None,
    budget: Budget | None = None,
    extra: Callable[[int | None], ClassTables | None] | None = None,
) -> ClassTables:
    """The smallest result of the constructions that fit Spot's automata (and ``extra``, built from the formula)."""
    best: ClassTables | None = None
    kept: list[tuple[str, ClassTables]] = []  # every result that passed, for the jump reductions
    capped = False  # a construction stopped at the budget's state limit
    tgba = make("GeneralizedBuchi", "deterministic")
    mark_all = tgba.acc().is_t()

    def attempts() -> Iterator[tuple[str, Callable[[int | None], ClassTables | None], bool]]:
        for twa in ([given] if given is not None else []) + [tgba]:
            for name, build in _constructions(read_twa(twa, aps)):
                yield name, build, twa.acc().is_t()
        if extra is not None and (best is None or best.size() >= _MASTER_FROM):
            yield "master", extra, mark_all
        for twa in _more_candidates(make, tgba, budget, lambda: None if best is None else _GROWTH * best.num_states):
            for name, build in _constructions(read_twa(twa, aps)):
                yield name, build, twa.acc().is_t()

    for name, build, safety in attempts():
        growth = _MASTER_GROWTH if name == "master" else _GROWTH
        limit = None if best is None else max(_MIN_LIMIT, growth * best.num_states)
        if budget is not None:
            budget.check(states=None if best is None else best.num_states)
            capped_here = limit is None or limit > budget.max_states
            limit = budget.max_states if capped_here else limit
        try:
            tables = build(limit)
        except TooLarge:
            capped = capped or (budget is not None and capped_here)
            continue
        if tables is None:
            continue
        tables = reduce_tables(tables, mark_all=safety)
        if name == "master":  # built letter by letter: letters read alike become one class
            tables = merge_letter_classes(tables)
        if best is not None and tables.size() > _SHRINK_RANGE * best.size():
            continue
        # Breakpoint and master-theorem states are only language-equivalent, not similar, to their jump
        # targets (see their modules); the ε-jumps-from-initial-states construction is kept only when certified.
        if name in _PROVED or _certified(tables):
            kept.append((name, tables))
            if best is None or _rank(tables) < _rank(best):
                best = tables
        else:
            assert name == "jumps", f"the {name} construction failed its good-for-MDPs check"
    if best is None and capped:
        raise budget.too_many_states()
    # The jump reductions cost more than most constructions: only for the results that may still win.
    # The range is taken before shrinking: a result that shrinks well would otherwise hide one that shrinks better.
    unshrunk = best.size() if best is not None else 0
    allowance = Allowance()
    for tables in sorted((t for _, t in kept), key=_rank):
        if tables.size() > _SHRINK_RANGE * unshrunk:
            break
        if any(tables.eps):
            tables = _shrink(tables, allowance)
        tables = _with_merges(tables)
        if _rank(tables) < _rank(best):
            best = tables
    if budget is not None and best is not None:
        budget.check(states=best.num_states)
    # Only an automaton without any accepting run (acceptance ``f``) fits no construction.
    return best if best is not None else only_sink(read_twa(tgba, aps).alphabet, 1)


def _more_candidates(
    make: Callable[..., spot.twa_graph],
    tgba: spot.twa_graph,
    budget: Budget | None,
    max_states: Callable[[], int | None],
) -> Iterator[spot.twa_graph]:
    """Spot's deterministic Emerson–Lei automaton, to try after the deterministic-preferring TGBA (none if that
    one is deterministic), asked for with at most ``max_states()`` states: Spot then gives up determinising
    early (the slowest part of its translation) and the result, no longer deterministic, is not used.
    Spot's deterministic parity automaton is not tried: on Owl's corpus it made 2 of 785 results smaller,
    by 3 states in all, at one more translation and construction for most formulas.
    """
    if spot.is_deterministic(tgba):
        return
    if budget is not None:
        budget.check()
    limit = max_states()
    twa = make("generic", "deterministic", xargs=None if limit is None else f"det-max-states={limit}")
    if spot.is_deterministic(twa):
        yield twa


def ldgba_tables_from_formula(
    formula: spot.formula, aps: tuple[str, ...], budget: Budget | None = None, split: bool = True
) -> ClassTables:
    """The smallest LDGBA our constructions find for an LTL formula.

    ``split``: also try the union of the disjuncts' LDGBAs (:mod:`._union`); the disjuncts themselves are
    translated without.
    """
    translated: dict[tuple, spot.twa_graph] = {}

    def make(*opts: str, xargs: str | None = None) -> spot.twa_graph:
        if (opts, xargs) not in translated:
            translated[opts, xargs] = spot.translate(formula, *opts, "medium", xargs=xargs)
        return translated[opts, xargs]

    best = _best(make, aps, budget=budget, extra=lambda limit: from_master_theorem(formula, aps, limit))
    if split and best.size() >= _MASTER_FROM:
        best = _union_of_disjuncts(formula, aps, best, budget)
    # Spot's deterministic Emerson–Lei automaton, if a candidate already asked for it (a bound on its size
    # changes only whether Spot gives up, not the automaton it gives).
    known = [a for (opts, _), a in translated.items() if opts == ("generic", "deterministic")]
    det = next((a for a in known if spot.is_deterministic(a)), None)
    # A deterministic result with one state per language is already as small as a deterministic automaton gets:
    # the minimiser would only spend its time proving it.
    if not any(best.eps) and distinct_languages(best) == best.size():
        return best
    smaller = minimal_dba(formula, aps, best.size(), budget, det=det)  # fewer states than best whenever found
    return best if smaller is None else smaller


def _with_merges(tables: ClassTables) -> ClassTables:
    """``tables`` with its language-equivalent deterministic-part states merged, then its jumps postponed past the
    one-successor targets the merges left, each where that is smaller and certified."""
    tables = _if_better(tables, merge_equivalent_states(tables))
    postponed = postpone_jumps(tables)
    return tables if postponed is tables else _if_better(tables, reduce_tables(postponed))


def _if_better(tables: ClassTables, candidate: ClassTables) -> ClassTables:
    """``candidate`` where it ranks below ``tables`` and is certified good for MDPs, else ``tables``."""
    if candidate is tables:
        return tables
    return candidate if _rank(candidate) < _rank(tables) and _certified(candidate) else tables


def _union_of_disjuncts(
    formula: spot.formula, aps: tuple[str, ...], best: ClassTables, budget: Budget | None
) -> ClassTables:
    """``best``, or a smaller union of the LDGBAs of the disjuncts of a split of ``formula`` (certified)."""
    for split in disjunct_splits(formula):
        parts = [ldgba_tables_from_formula(d, aps, budget, split=False) for d in split]
        try:
            tables = union_tables(parts, limit=max(_MIN_LIMIT, _GROWTH * best.num_states))
        except TooLarge:
            continue
        tables = reduce_tables(tables)
        if tables.size() > _SHRINK_RANGE * best.size() or not _certified(tables):
            continue
        tables = _shrink(tables, Allowance())
        tables = _with_merges(tables)
        if _rank(tables) < _rank(best):
            best = tables
    return best


def ldgba_tables_from_twa(twa: spot.twa_graph, aps: tuple[str, ...], budget: Budget | None = None) -> ClassTables:
    """The smallest LDGBA our constructions find for a Spot automaton (any acceptance)."""
    if not twa.is_existential():
        twa = spot.remove_alternation(twa)
    # The automaton as given comes first: an LDGBA written as HOA (ours, Owl's) reads back as it was.
    return _best(lambda *opts, xargs=None: spot.postprocess(twa, *opts, xargs=xargs), aps, given=twa, budget=budget)
