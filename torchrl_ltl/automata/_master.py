"""The LDGBA of the master theorem (Esparza, Křetínský, Sickert, LICS 2018), built from the formula itself.

A word ``w`` satisfies an LTL formula ``φ`` (negation normal form) iff for some set ``X`` of its
μ-subformulas (``F``, ``U``, ``M``) and ``Y`` of its ν-subformulas (``G``, ``R``, ``W``):

1. from some position ``i`` on, ``af(φ, w[:i])[X]ν`` holds (a safety formula: μ-subformulas outside
   ``X`` replaced by false, those in ``X`` by their weak forms, ``F ψ`` by true, ``ψ U χ`` by ``ψ W χ``);
2. every ``ψ ∈ X`` has ``GF ψ[Y]μ`` (a co-safety formula inside: dually, ν-subformulas in ``Y`` by true,
   the others by their strong forms);
3. every ``ψ ∈ Y`` has ``FG ψ[X]ν``.

``af`` is the after-function: the formula that the rest of the word must satisfy. The initial part runs
``af`` deterministically, one state per formula up to propositional equivalence; an ε-jump guesses
``(X, Y)`` and the deterministic part checks 1 and 3 as one safety formula from the jump on and 2 with one
``F ψ[Y]μ`` tracker at a time, round robin, set ``k`` marked when tracker ``k`` is fulfilled. This is how
Owl's LDBAs are built: for ``G((a & F b) | (c & F d))`` the guesses are which of ``F b``, ``F d`` recur,
and each deterministic component is a single state where the subset and breakpoint constructions
need a product of trackers.

Jumping later only helps: the safety formula of a later jump is implied by the one of an earlier jump
moved along, and the trackers restart with nothing lost (their conditions are suffix-closed).
"""

from __future__ import annotations

from collections.abc import Hashable

import numpy as np
import spot
from spot import buddy

from ._omega import Alphabet
from ._tables import SINK, ClassTables, TooLarge, grow

__all__ = ["from_master_theorem", "MAX_GUESS_FORMULAS", "MAX_LETTERS", "MAX_WORK"]

#: Guesses are subsets of this many candidate subformulas at most (``2**n`` guesses per state).
MAX_GUESS_FORMULAS = 8
#: The construction reads letters one by one (no letter classes): at most this many.
MAX_LETTERS = 64
#: Successor computations (a state and a valuation of the propositions it reads) before giving up.
MAX_WORK = 1_500
#: Formulas nested deeper than this are left to the other constructions: this one recurses over the formula.
MAX_DEPTH = 200

_MU = {spot.op_F, spot.op_U, spot.op_M}
_NU = {spot.op_G, spot.op_R, spot.op_W}
_LTL = _MU | _NU | {spot.op_tt, spot.op_ff, spot.op_ap, spot.op_Not, spot.op_And, spot.op_Or, spot.op_X}
_TT, _FF = spot.formula.tt(), spot.formula.ff()


class _Formulas:
    """Formulas up to propositional equivalence (temporal subformulas are BDD variables) and ``af`` on letters."""

    def __init__(self, aps: tuple[str, ...]) -> None:
        self._dict = spot.make_bdd_dict()
        self._owner = spot.make_twa_graph(self._dict)  # keeps the variables of the atoms registered
        # Keys are formula ids: Spot's formula comparison goes through Python wrappers and dominates otherwise.
        self._bit = {spot.formula.ap(p).id(): i for i, p in enumerate(aps)}
        self._bdds: dict[int, buddy.bdd] = {}
        self._canon: dict[int, tuple[spot.formula, buddy.bdd]] = {}
        self._af: dict[tuple[int, int], spot.formula] = {}
        self._masks: dict[int, int] = {}
        self._nodes: dict[int, tuple] = {}

    def now_mask(self, f: spot.formula) -> int:
        """Bits of the propositions that ``af(f, ·)`` reads (those outside every ``X``)."""
        kind, kids, i, _ = self._node(f)
        m = self._masks.get(i)
        if m is None:
            if kind == spot.op_ap:
                m = 1 << self._bit[i]
            elif kind == spot.op_X:
                m = 0
            else:
                m = 0
                for c in kids:
                    m |= self.now_mask(c)
            self._masks[i] = m
        return m

    def _bdd(self, f: spot.formula) -> buddy.bdd:
        kind, kids, i, _ = self._node(f)
        b = self._bdds.get(i)
        if b is None:
            if kind == spot.op_tt:
                b = buddy.bddtrue
            elif kind == spot.op_ff:
                b = buddy.bddfalse
            elif kind == spot.op_And:
                b = buddy.bddtrue
                for c in kids:
                    b = b & self._bdd(c)
            elif kind == spot.op_Or:
                b = buddy.bddfalse
                for c in kids:
                    b = b | self._bdd(c)
            elif kind == spot.op_Not:  # negation normal form: only in front of a proposition
                b = buddy.bdd_not(self._bdd(kids[0]))
            else:
                b = buddy.bdd_ithvar(self._owner.register_ap(f"__atom{len(self._bdds)}"))
            self._bdds[i] = b
        return b

    def canonical(self, f: spot.formula) -> tuple[int, spot.formula]:
        """``(key, representative)``: propositionally equivalent formulas share both."""
        b = self._bdd(f)
        key = b.id()
        if key not in self._canon:
            self._canon[key] = (f, b)  # holding the BDD keeps its node, hence its id, alive
        return key, self._canon[key][0]

    def rep(self, key: int) -> spot.formula:
        """The representative formula of a canonical key."""
        return self._canon[key][0]

    def is_true(self, f: spot.formula) -> bool:
        return self._bdd(f) == buddy.bddtrue

    def is_false(self, f: spot.formula) -> bool:
        return self._bdd(f) == buddy.bddfalse

    def _node(self, f: spot.formula) -> tuple:
        """``(kind, children, id)`` of ``f``, cached: walking a formula's children through Spot costs microseconds."""
        i = f.id()
        node = self._nodes.get(i)
        if node is None:
            node = self._nodes[i] = (f.kind(), tuple(f), i, f)
        return node

    def after(self, f: spot.formula, letter: int) -> spot.formula:
        """``af(f, letter)``: what the word after ``letter`` must satisfy for ``letter · word`` to satisfy ``f``."""
        kind, kids, i, _ = self._node(f)
        key = (i, letter)
        r = self._af.get(key)
        if r is None:
            if kind in (spot.op_tt, spot.op_ff):
                r = f
            elif kind == spot.op_ap:
                r = _TT if letter >> self._bit[i] & 1 else _FF
            elif kind == spot.op_Not:
                r = _FF if letter >> self._bit[kids[0].id()] & 1 else _TT
            elif kind == spot.op_And:
                r = spot.formula.And([self.after(c, letter) for c in kids])
            elif kind == spot.op_Or:
                r = spot.formula.Or([self.after(c, letter) for c in kids])
            elif kind == spot.op_X:
                r = kids[0]
            elif kind == spot.op_G:
                r = spot.formula.And([self.after(kids[0], letter), f])
            elif kind == spot.op_F:
                r = spot.formula.Or([self.after(kids[0], letter), f])
            elif kind in (spot.op_U, spot.op_W):
                now, then = self.after(kids[0], letter), self.after(kids[1], letter)
                r = spot.formula.Or([then, spot.formula.And([now, f])])
            else:  # R, M
                now, then = self.after(kids[0], letter), self.after(kids[1], letter)
                r = spot.formula.And([then, spot.formula.Or([now, f])])
            self._af[key] = r
        return r


def _nu_part(f: spot.formula, chosen: frozenset, memo: dict | None = None) -> spot.formula:
    """``f[X]ν``: μ-subformulas outside ``chosen`` become false, those in it weak (``U`` -> ``W``, ``M`` -> ``R``).

    ``memo`` caches the results of one ``chosen`` by formula id.
    """
    i = f.id()
    if memo is not None and i in memo:
        return memo[i]
    kind = f.kind()
    if kind in _MU:
        if i not in chosen:
            r = _FF
        elif kind == spot.op_F:
            r = _TT
        else:
            weak = spot.formula.W if kind == spot.op_U else spot.formula.R
            r = weak(_nu_part(f[0], chosen, memo), _nu_part(f[1], chosen, memo))
    elif f.is_boolean():
        r = f
    else:
        r = f.map(lambda c: _nu_part(c, chosen, memo))
    if memo is not None:
        memo[i] = r
    return r


def _mu_part(f: spot.formula, chosen: frozenset) -> spot.formula:
    """``f[Y]μ``: ν-subformulas in ``chosen`` become true, the others strong (``W`` -> ``U``, ``R`` -> ``M``)."""
    kind = f.kind()
    if kind in _NU:
        if f.id() in chosen:
            return _TT
        if kind == spot.op_G:
            return _FF
        strong = spot.formula.U if kind == spot.op_W else spot.formula.M
        return strong(_mu_part(f[0], chosen), _mu_part(f[1], chosen))
    if f.is_boolean():
        return f
    return f.map(lambda c: _mu_part(c, chosen))


def _candidates(f: spot.formula) -> tuple[list[spot.formula], list[spot.formula]] | None:
    """μ-subformulas under a ν-operator and ν-subformulas under a μ-operator (the others need no guess).

    None when ``f`` uses an operator outside LTL in negation normal form.
    """
    mu: dict[spot.formula, None] = {}
    nu: dict[spot.formula, None] = {}
    seen: set[tuple[spot.formula, bool, bool]] = set()
    todo = [(f, False, False)]
    while todo:
        g, under_nu, under_mu = todo.pop()
        if (g, under_nu, under_mu) in seen:
            continue
        seen.add((g, under_nu, under_mu))
        kind = g.kind()
        if kind not in _LTL:
            return None
        if kind in _MU and under_nu:
            mu.setdefault(g)
        if kind in _NU and under_mu:
            nu.setdefault(g)
        for c in g:
            todo.append((c, under_nu or kind in _NU, under_mu or kind in _MU))
    return list(mu), list(nu)


def _ltl_nnf(formula: spot.formula) -> spot.formula:
    return spot.negative_normal_form(spot.unabbreviate(formula, "ei^"))


def _depth(formula: spot.formula) -> int:
    """The nesting depth of ``formula``, without recursion (shared subformulas are visited once)."""
    depth: dict[int, int] = {}
    stack = [formula]
    while stack:
        f = stack[-1]
        children = [c for c in f if c.id() not in depth]
        if children:
            stack.extend(children)
            continue
        stack.pop()
        depth[f.id()] = 1 + max((depth[c.id()] for c in f), default=0)
    return depth[formula.id()]


def from_master_theorem(formula: spot.formula, aps: tuple[str, ...], limit: int | None = None) -> ClassTables | None:
    """The master-theorem LDGBA of ``formula`` over the letters of ``aps``.

    Returns:
        The tables, or None when the construction does not apply: more than :data:`MAX_LETTERS` letters,
        more than :data:`MAX_GUESS_FORMULAS` subformulas to guess about, a formula nested deeper than
        :data:`MAX_DEPTH`, or operators outside LTL.

    Raises:
        TooLarge: more than ``limit`` states, or more than :data:`MAX_WORK` successor computations.

    Examples:
        >>> import spot
        >>> t = from_master_theorem(spot.formula("G((a & F b) | (c & F d))"), ("a", "b", "c", "d"))
        >>> bool(t.det[t.initial]), len(t.eps[t.initial]) > 0
        (False, True)
    """
    num_letters = 2 ** len(aps)
    if num_letters > MAX_LETTERS or _depth(formula) > MAX_DEPTH:
        return None
    phi = _ltl_nnf(formula)
    found = _candidates(phi)
    if found is None or len(found[0]) + len(found[1]) > MAX_GUESS_FORMULAS:
        return None
    mu, nu = found
    algebra = _Formulas(aps)
    guesses = []  # (X, Y, trackers): trackers are the formulas ``F ψ[Y]μ`` for ``ψ ∈ X``
    for bits in range(2 ** (len(mu) + len(nu))):
        chosen_mu = frozenset(g.id() for i, g in enumerate(mu) if bits >> i & 1)
        chosen_nu = frozenset(g.id() for i, g in enumerate(nu) if bits >> (len(mu) + i) & 1)
        checks = [_mu_part(g[0] if g.kind() == spot.op_F else g, chosen_nu) for g in mu if g.id() in chosen_mu]
        if any(algebra.is_false(c) for c in checks):
            continue  # ``GF false`` never holds
        trackers = tuple(algebra.canonical(spot.formula.F(c))[0] for c in checks if not algebra.is_true(c))
        stays = [spot.formula.G(_nu_part(g, chosen_mu)) for g in nu if g.id() in chosen_nu]
        guesses.append((chosen_mu, stays, trackers))
    num_sets = max([1] + [len(t) for _, _, t in guesses])
    letters = np.arange(num_letters)
    alphabet = Alphabet(aps, letters, letters.copy())

    # State keys hold the canonical keys of formulas (ints): hashing formulas themselves is slow.
    tt_key = algebra.canonical(_TT)[0]

    def initial_row(f: spot.formula, letter: int):
        nxt = algebra.after(f, letter)
        return SINK if algebra.is_false(nxt) else ("N", algebra.canonical(nxt)[0]), 0

    def det_row(key: tuple, letter: int):
        _, safety, g, k, tracker = key
        trackers = guesses[g][2]
        always = ((1 << num_sets) - 1) & ~((1 << len(trackers)) - 1)
        nxt = algebra.after(algebra.rep(safety), letter)
        if algebra.is_false(nxt):
            return SINK, 0
        nxt = algebra.canonical(nxt)[0]
        if not trackers:
            return ("D", nxt, g, 0, tt_key), always
        moved = algebra.after(algebra.rep(tracker), letter)
        if algebra.is_true(moved):
            k2 = (k + 1) % len(trackers)
            return ("D", nxt, g, k2, trackers[k2]), always | 1 << k
        return ("D", nxt, g, k, algebra.canonical(moved)[0]), always

    work = [0]

    def row_of(mask: int, entry) -> list:
        """``entry(letter)`` for every letter, computed once per valuation of the propositions in ``mask``."""
        done: dict[int, tuple] = {}
        row = []
        for letter in range(num_letters):
            key = letter & mask
            if key not in done:
                done[key] = entry(key)
            row.append(done[key])
        work[0] += len(done)
        if work[0] > MAX_WORK:
            raise TooLarge(limit)
        return row

    jump_targets: dict[tuple[int, int], tuple | None] = {}
    nu_memos: list[dict] = [{} for _ in guesses]

    def jump(f_key: int, g: int) -> tuple | None:
        """The deterministic state that guess ``g`` jumps to from initial-part formula ``f_key`` (None: false)."""
        if (f_key, g) not in jump_targets:
            chosen_mu, stays, trackers = guesses[g]
            safety = spot.formula.And([_nu_part(algebra.rep(f_key), chosen_mu, nu_memos[g])] + stays)
            jump_targets[f_key, g] = (
                None
                if algebra.is_false(safety)
                else ("D", algebra.canonical(safety)[0], g, 0, trackers[0] if trackers else tt_key)
            )
        return jump_targets[f_key, g]

    def expand(key: Hashable):
        if key[0] == "N":
            f = algebra.rep(key[1])
            jumps = [t for t in (jump(key[1], g) for g in range(len(guesses))) if t is not None]
            return False, row_of(algebra.now_mask(f), lambda letter: initial_row(f, letter)), jumps
        mask = algebra.now_mask(algebra.rep(key[1])) | algebra.now_mask(algebra.rep(key[4]))
        return True, row_of(mask, lambda letter: det_row(key, letter)), ()

    if algebra.is_false(phi):
        return None
    return grow(alphabet, num_sets, ("N", algebra.canonical(phi)[0]), expand, limit)
