"""The LDGBA object: a limit-deterministic generalized Büchi automaton as lookup tables."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import torch

from ..errors import AutomatonStructureError, TooManyPropositionsError, UnknownPropositionError
from ._budget import DEFAULT_MAX_STATES, DEFAULT_SECONDS, Budget
from ._graph import accepting_sccs, distinct_edges

__all__ = ["LDGBA", "LDGBATensors", "MAX_PROPOSITIONS"]

#: The label alphabet is every valuation of the propositions, 2**|AP| columns per table.
MAX_PROPOSITIONS = 16

Label = "int | Iterable[str]"


def too_many_propositions(aps: Sequence[str]) -> TooManyPropositionsError:
    """The error for more than :data:`MAX_PROPOSITIONS` propositions, with the reason."""
    return TooManyPropositionsError(
        f"{len(aps)} atomic propositions {list(aps)}: at most {MAX_PROPOSITIONS} are supported, "
        f"because the label alphabet has 2**|AP| letters and every table has one column per letter. "
        f"Merge propositions or drop the ones the task does not use."
    )


class LDGBATensors(NamedTuple):
    """What the product transform and the oracle read from an automaton.

    Attributes:
        delta: long ``[Q, 2**|AP|]``, successor of each state for each label bitmask.
        marks: long ``[Q, 2**|AP|]``, bitmask of the acceptance sets of that transition.
        eps: long ``[Q, E]``, ε-successors of each state, ``-1`` where there are fewer than ``E``.
        deterministic: bool ``[Q]``, True for the deterministic (accepting) part ``Q_D``.
    """

    delta: torch.Tensor
    marks: torch.Tensor
    eps: torch.Tensor
    deterministic: torch.Tensor


def _as_int_table(name: str, value, shape: tuple[int, ...] | None = None) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype == bool or not np.issubdtype(array.dtype, np.integer):
        if array.size and not np.all(np.equal(np.mod(array, 1), 0)):
            raise AutomatonStructureError(f"{name} must hold integers, got dtype {array.dtype}.")
    array = array.astype(np.int64)
    if shape is not None and array.shape != shape:
        raise AutomatonStructureError(f"{name} must have shape {list(shape)}, got {list(array.shape)}.")
    return array


def _eps_table(eps, num_states: int) -> np.ndarray:
    """Accepts ``[Q, E]`` with ``-1`` padding or one sequence of successors per state."""
    if eps is None:
        return np.full((num_states, 0), -1, dtype=np.int64)
    if isinstance(eps, (np.ndarray, torch.Tensor)):
        table = _as_int_table("eps", eps.cpu().numpy() if isinstance(eps, torch.Tensor) else eps)
        if table.ndim != 2 or table.shape[0] != num_states:
            raise AutomatonStructureError(f"eps must have shape [{num_states}, E], got {list(table.shape)}.")
        rows = [[int(x) for x in row if x != -1] for row in table]
    else:
        rows = [list(row) for row in eps]
        if len(rows) != num_states:
            raise AutomatonStructureError(
                f"eps must list the ε-successors of each of the {num_states} states, got {len(rows)} rows."
            )
    width = max((len(r) for r in rows), default=0)
    out = np.full((num_states, width), -1, dtype=np.int64)
    for q, row in enumerate(rows):
        if len(set(row)) != len(row):
            raise AutomatonStructureError(f"state {q} lists the same ε-successor twice: {row}.")
        for e, dst in enumerate(row):
            if not 0 <= int(dst) < num_states:
                raise AutomatonStructureError(
                    f"ε-jump {q} -> {dst} points outside the {num_states} states (use ids 0..{num_states - 1})."
                )
            out[q, e] = int(dst)
    return out


class LDGBA:
    """A limit-deterministic generalized Büchi automaton with transition-based acceptance.

    States are ``0 .. Q-1``; the alphabet is every label bitmask over ``aps`` (bit ``i`` set means
    ``aps[i]`` holds), so the transition function is a table ``delta[q, label]``. Nondeterminism is
    only in the explicit ε-jumps ``eps``, from the initial part ``Q_N`` into the deterministic part
    ``Q_D``. A run is accepting when it takes transitions of every acceptance set infinitely often.

    The constructor validates the paper's LDGBA definition: ``Q_D`` is closed under ``delta``,
    ε-jumps go only from ``Q_N`` to ``Q_D``, acceptance marks sit only on transitions leaving ``Q_D``.

    Args:
        aps: names of the atomic propositions, in bit order (at most 16).
        delta: ``[Q, 2**len(aps)]`` successor table.
        marks: ``[Q, 2**len(aps)]`` acceptance-set bitmask of each transition.
        eps: ε-successors, ``[Q, E]`` padded with ``-1`` or one sequence per state; ``None`` for none.
        deterministic: ``[Q]`` bool; by default every state reachable from an ε-target (all states
            when there is no ε-jump).
        initial: the initial state.
        num_sets: number of acceptance sets (at least 1: the trivial acceptance ``t`` is one set
            marked on every transition that does not lead to the rejecting sink).
        formula: the LTL formula this automaton was made from, if any (kept for display).

    Examples:
        The automaton of ``GF(a & F b) & G !c`` (the paper's Task 2), written by hand:

        >>> import torch
        >>> from torchrl_ltl.automata import LDGBA
        >>> aps = ["a", "b", "c"]
        >>> labels = torch.arange(8)
        >>> a, b, c = (labels >> 0) & 1, (labels >> 1) & 1, (labels >> 2) & 1
        >>> delta = torch.stack([
        ...     torch.where(c == 1, 2, torch.where(a == 1, 1, 0)),   # q0: wait for a
        ...     torch.where(c == 1, 2, torch.where(b == 1, 0, 1)),   # q1: wait for b
        ...     torch.full((8,), 2),                                 # q2: trap
        ... ])
        >>> marks = torch.stack([(delta[0] == 1).long(), (delta[1] == 0).long(), torch.zeros(8, dtype=torch.long)])
        >>> aut = LDGBA(aps, delta, marks, num_sets=1)
        >>> aut.num_states, aut.sink, aut.num_eps
        (3, 2, 0)
        >>> aut.accepts(prefix=[set()], cycle=[{"a"}, {"b"}])
        True
        >>> aut.accepts(prefix=[{"a"}], cycle=[{"c"}])
        False
    """

    def __init__(
        self,
        aps: Sequence[str],
        delta,
        marks,
        eps=None,
        deterministic=None,
        *,
        initial: int = 0,
        num_sets: int = 1,
        formula: str | None = None,
    ) -> None:
        aps = tuple(aps)
        if any(not isinstance(p, str) or not p for p in aps):
            raise AutomatonStructureError(f"aps must be non-empty strings, got {list(aps)}.")
        if len(set(aps)) != len(aps):
            dup = sorted({p for p in aps if aps.count(p) > 1})
            raise AutomatonStructureError(f"aps lists {dup} more than once; give each proposition once.")
        if len(aps) > MAX_PROPOSITIONS:
            raise too_many_propositions(aps)
        delta = _as_int_table("delta", delta.cpu().numpy() if isinstance(delta, torch.Tensor) else delta)
        if delta.ndim != 2 or delta.shape[0] < 1 or delta.shape[1] != 2 ** len(aps):
            raise AutomatonStructureError(
                f"delta must have shape [Q, 2**{len(aps)}] = [Q, {2 ** len(aps)}] with Q >= 1, got {list(delta.shape)}."
            )
        num_states = delta.shape[0]
        if delta.min() < 0 or delta.max() >= num_states:
            bad = np.argwhere((delta < 0) | (delta >= num_states))[0]
            raise AutomatonStructureError(
                f"delta[{bad[0]}, {bad[1]}] = {delta[tuple(bad)]} is not a state id in 0..{num_states - 1}."
            )
        if not isinstance(num_sets, (int, np.integer)) or num_sets < 1 or num_sets > 62:
            raise AutomatonStructureError(
                f"num_sets must be an int in 1..62, got {num_sets!r} (trivial acceptance `t` is one set "
                f"marked on every transition that avoids the rejecting sink)."
            )
        marks = _as_int_table("marks", marks.cpu().numpy() if isinstance(marks, torch.Tensor) else marks, delta.shape)
        if marks.min() < 0 or marks.max() >= 2**num_sets:
            raise AutomatonStructureError(
                f"marks must be bitmasks of {num_sets} acceptance sets (0..{2**num_sets - 1}), "
                f"got values in {marks.min()}..{marks.max()}."
            )
        eps_table = _eps_table(eps, num_states)
        if not isinstance(initial, (int, np.integer)) or not 0 <= initial < num_states:
            raise AutomatonStructureError(f"initial = {initial!r} is not a state id in 0..{num_states - 1}.")

        if deterministic is None:
            det = self._reach(delta, eps_table[eps_table >= 0]) if eps_table.size else np.ones(num_states, bool)
        else:
            det = np.asarray(deterministic.cpu() if isinstance(deterministic, torch.Tensor) else deterministic)
            if det.shape != (num_states,):
                raise AutomatonStructureError(f"deterministic must have shape [{num_states}], got {list(det.shape)}.")
            det = det.astype(bool)

        self._aps = aps
        self._delta = delta
        self._marks = marks
        self._eps = eps_table
        self._det = det
        self._initial = int(initial)
        self._num_sets = int(num_sets)
        self.formula = formula
        for array in (self._delta, self._marks, self._eps, self._det):
            array.setflags(write=False)
        self._check_structure()
        self._rejecting = self._compute_rejecting()
        self._sink = self._find_sink()

    # ------------------------------------------------------------------ constructors
    @classmethod
    def _from_class_tables(cls, tables, formula: str | None) -> LDGBA:
        letters = tables.alphabet.letter_class
        return cls(
            tables.alphabet.aps,
            tables.delta[:, letters],
            tables.marks[:, letters],
            eps=tables.eps,
            deterministic=tables.det,
            initial=tables.initial,
            num_sets=tables.num_sets,
            formula=formula,
        )

    @classmethod
    def from_ltl(
        cls,
        formula: str,
        aps: Sequence[str] | None = None,
        *,
        timeout: float = DEFAULT_SECONDS,
        max_states: int = DEFAULT_MAX_STATES,
    ) -> LDGBA:
        """Translate an LTL formula with Spot and make the result limit-deterministic.

        Spot's small transition-based generalized Büchi automaton (deterministic when Spot finds one) is
        used as it is when deterministic; a semi-deterministic one gets a subset-construction initial part
        with explicit ε-jumps; otherwise it is semi-determinised by breakpoints. The master-theorem
        construction (the formula's own after-function, ε-jumps that guess which subformulas recur), and
        Spot's deterministic Emerson–Lei and parity automata are tried as well, and the smallest result
        (after collapsing dead states into one rejecting sink, merging equivalent states, dropping
        dominated ε-jumps and adding covered ones) is kept. The acceptance stays
        generalized; acceptance ``t`` (safety) becomes one set marked on every transition that avoids the sink.

        Args:
            formula: Spot syntax (``G F X U R W M``, ``! & | -> <-> xor``, ``true``/``false``), also the
                UTF-8 operators ``□ ◇ ○ ∧ ∨ ¬``.
            aps: proposition order (bit ``i`` of a label is ``aps[i]``); default: the formula's propositions,
                sorted. Extra names are allowed (the world may have more labels than the task uses).
            timeout: wall seconds the translation may take (``math.inf``: no limit). Long formulas run in a
                worker process, so the timeout and Ctrl-C stop them at once.
            max_states: states the LDGBA, and every automaton built on the way to it, may have.

        Raises:
            LTLSyntaxError: the formula does not parse (the message shows a caret under the error).
            UnknownPropositionError: ``aps`` lacks a proposition of the formula (the message names them).
            TooManyPropositionsError: more than 16 propositions.
            TranslationBudgetError: the translation needs more than ``timeout`` seconds or ``max_states`` states.

        Examples:
            >>> from torchrl_ltl.automata import LDGBA
            >>> aut = LDGBA.from_ltl("GF(a & F b) & G !c")
            >>> aut.aps, aut.num_states, aut.num_sets, aut.num_eps, aut.sink
            (('a', 'b', 'c'), 2, 2, 0, 1)
            >>> aut.accepts(prefix=[], cycle=[{"a"}, {"b"}]), aut.accepts(prefix=[{"c"}], cycle=[{"a", "b"}])
            (True, False)
            >>> LDGBA.from_ltl("FG a | GF b").num_eps > 0
            True
            >>> LDGBA.from_ltl("□◇a", aps=["b", "a"]).aps
            ('b', 'a')
        """
        import spot

        from ._spot import formula_aps, parse_formula, resolve_aps
        from ._translate import ldgba_tables_from_formula
        from ._worker import IN_PROCESS_LENGTH, translate_in_worker

        budget = Budget(str(formula), seconds=timeout, max_states=max_states)
        parsed = parse_formula(formula)
        aps = resolve_aps(formula_aps(parsed), aps, source=f"the formula {str(formula)!r}")
        if spot.length(parsed) > IN_PROCESS_LENGTH:
            tables = translate_in_worker(str(parsed), aps, budget)
        else:
            tables = ldgba_tables_from_formula(parsed, aps, budget)
        return cls._from_class_tables(tables, formula=str(formula))

    @classmethod
    def from_spot(cls, twa, aps: Sequence[str] | None = None, formula: str | None = None) -> LDGBA:
        """Make a Spot automaton (``spot.twa_graph``, any acceptance condition) limit-deterministic.

        The same constructions as :meth:`from_ltl` are applied to the automaton and to Spot's
        simplifications of it; the language is kept.

        Args:
            twa: the automaton.
            aps: proposition order; default: the automaton's propositions, sorted. Extra names are allowed.
            formula: a formula to remember for display, if the automaton came from one.

        Examples:
            >>> import spot
            >>> from torchrl_ltl.automata import LDGBA
            >>> aut = LDGBA.from_spot(spot.translate("F G a"))
            >>> aut.num_states, aut.num_eps, aut.accepts([set()], [{"a"}])
            (3, 1, True)
        """
        import spot

        from ._spot import resolve_aps
        from ._translate import ldgba_tables_from_twa

        if not isinstance(twa, spot.twa_graph):
            raise TypeError(f"from_spot expects a spot.twa_graph, got {type(twa).__name__}; use from_hoa for HOA text.")
        aps = resolve_aps([p.ap_name() for p in twa.ap()], aps, source="the automaton")
        return cls._from_class_tables(ldgba_tables_from_twa(twa, aps), formula=formula)

    @classmethod
    def from_hoa(cls, text_or_path, aps: Sequence[str] | None = None) -> LDGBA:
        """Read an automaton in the HOA format (text, or the path of a file holding it), any acceptance.

        ``from_hoa(aut.to_hoa())`` gives back an automaton with the same language; the automaton as written
        is tried first, so one without ε-jumps comes back with the same tables unless Spot finds a smaller
        one. Automata written by Owl (``ltl2ldba``, ``ltl2ldgba``) or Spot read as well; any acceptance.

        Raises:
            HOAParseError: the text does not parse; the message names the line and shows it.

        Examples:
            >>> from torchrl_ltl.automata import LDGBA
            >>> aut = LDGBA.from_ltl("G(a -> F b)")
            >>> back = LDGBA.from_hoa(aut.to_hoa())
            >>> (back.to_tensors().delta == aut.to_tensors().delta).all().item()
            True
        """
        from ._hoa import parse_hoa

        twa, _ = parse_hoa(text_or_path)
        name = twa.get_name()
        return cls.from_spot(twa, aps=aps, formula=name)

    @classmethod
    def from_edges(
        cls,
        aps: Sequence[str],
        edges,
        *,
        eps=None,
        initial: int = 0,
        num_sets: int | None = None,
        deterministic=None,
        formula: str | None = None,
    ) -> LDGBA:
        """Write an automaton by hand: labelled edges with propositional guards, and explicit ε-jumps.

        Letters that no edge of a state reads lead to a rejecting sink (added as the last state).

        Args:
            aps: proposition names in bit order.
            edges: ``(src, guard, dst)`` or ``(src, guard, dst, sets)`` with ``guard`` a propositional
                formula over ``aps`` (``"a & !c"``, ``"true"``) and ``sets`` the acceptance sets of the
                edge (``{0}``); the guards of one state must not overlap.
            eps: ε-jumps, ``{src: [dst, ...]}`` or ``[(src, dst), ...]``.
            initial: the initial state.
            num_sets: number of acceptance sets (default: as many as the edges use, at least 1).
            deterministic: the deterministic part (default: every state reachable from an ε-target, or
                all states when there is no ε-jump).
            formula: an LTL formula to remember for display.

        Examples:
            The authors' automaton for Task 1, ``(GF a | GF b) & G !c`` (Owl's ``ltl2ldba``):

            >>> from torchrl_ltl.automata import LDGBA
            >>> task1 = LDGBA.from_edges(
            ...     ["a", "b", "c"],
            ...     [
            ...         (0, "!c", 0),
            ...         (1, "a & !c", 1, {0}), (1, "!a & !c", 1),
            ...         (2, "b & !c", 2, {0}), (2, "!b & !c", 2),
            ...     ],
            ...     eps={0: [1, 2]},
            ... )
            >>> task1.num_states, task1.sink, task1.to_tensors().eps.tolist()[0]
            (4, 3, [1, 2])
            >>> task1.accepts([], [{"b"}, set()]), task1.accepts([{"a"}], [{"c"}])
            (True, False)
        """
        from ._edges import tables_from_edges

        aps, delta, marks, rows, num_sets = tables_from_edges(aps, edges, eps, initial, num_sets)
        return cls(aps, delta, marks, eps=rows, deterministic=deterministic, initial=initial, num_sets=num_sets,
                   formula=formula)  # fmt: skip

    # ------------------------------------------------------------------ structure
    @staticmethod
    def _reach(delta: np.ndarray, sources: np.ndarray) -> np.ndarray:
        seen = np.zeros(delta.shape[0], bool)
        seen[sources] = True
        frontier = np.unique(sources)
        while frontier.size:
            nxt = np.unique(delta[frontier])
            frontier = nxt[~seen[nxt]]
            seen[frontier] = True
        return seen

    def _check_structure(self) -> None:
        det, delta = self._det, self._delta
        leaks = np.argwhere(det[:, None] & ~det[delta])
        if leaks.size:
            q, label = leaks[0]
            raise AutomatonStructureError(
                f"the deterministic part is not closed: state {q} (deterministic) reads label {label} "
                f"{self.label_names(int(label))} and moves to state {delta[q, label]} (not deterministic). "
                f"Mark state {delta[q, label]} deterministic or change the transition."
            )
        for q, row in enumerate(self._eps):
            for dst in row[row >= 0]:
                if det[q] or not det[dst]:
                    raise AutomatonStructureError(
                        f"ε-jump {q} -> {dst} breaks the LDGBA definition: ε-jumps go only from the initial "
                        f"part to the deterministic part (state {q} deterministic={bool(det[q])}, "
                        f"state {dst} deterministic={bool(det[dst])})."
                    )
        marked = np.argwhere(~det[:, None] & (self._marks != 0))
        if marked.size:
            q, label = marked[0]
            raise AutomatonStructureError(
                f"transition {q} --{self.label_names(int(label))}--> {delta[q, label]} carries acceptance "
                f"marks {int(self._marks[q, label])} but state {q} is in the initial part; acceptance is only "
                f"allowed on transitions of the deterministic part."
            )

    def _edges(self) -> list[tuple[int, int, int]]:
        """Distinct ``(src, dst, marks)`` of the labelled transitions plus unmarked ε-jumps."""
        edges = [tuple(t) for t in distinct_edges(self._delta, self._marks).tolist()]
        edges += [(int(q), int(d), 0) for q, row in enumerate(self._eps) for d in row[row >= 0]]
        return edges

    def _compute_rejecting(self) -> np.ndarray:
        edges = self._edges()
        comp, good = accepting_sccs(edges, self.num_states, self._num_sets)
        alive = np.array([c in good for c in comp], bool)
        # Backward closure: a state is alive if an edge leads to an alive state.
        changed = True
        while changed:
            changed = False
            for src, dst, _ in edges:
                if alive[dst] and not alive[src]:
                    alive[src] = changed = True
        return ~alive

    def _find_sink(self) -> int | None:
        loops = (self._delta == np.arange(self.num_states)[:, None]).all(1) & (self._marks == 0).all(1)
        loops &= (self._eps < 0).all(1)
        ids = np.flatnonzero(loops & self._rejecting)
        return int(ids[0]) if ids.size else None

    # ------------------------------------------------------------------ attributes
    @property
    def aps(self) -> tuple[str, ...]:
        """Atomic proposition names in bit order."""
        return self._aps

    @property
    def num_states(self) -> int:
        return int(self._delta.shape[0])

    @property
    def num_sets(self) -> int:
        """Number of acceptance sets (generalized Büchi)."""
        return self._num_sets

    @property
    def num_eps(self) -> int:
        """``E``: the most ε-jumps any state offers (the product adds this many actions)."""
        return int(self._eps.shape[1])

    @property
    def initial(self) -> int:
        return self._initial

    @property
    def sink(self) -> int | None:
        """The rejecting sink (a state that loops on every label with no marks), or None."""
        return self._sink

    @property
    def deterministic(self) -> np.ndarray:
        """bool ``[Q]``: membership of the deterministic part ``Q_D``."""
        return self._det

    @property
    def rejecting(self) -> np.ndarray:
        """bool ``[Q]``: states from which no accepting run exists (ε-jumps included)."""
        return self._rejecting

    def to_tensors(self, device: torch.device | str | None = None) -> LDGBATensors:
        """The tables as torch tensors (``delta``, ``marks``, ``eps``, ``deterministic``)."""
        return LDGBATensors(
            delta=torch.as_tensor(self._delta.copy(), dtype=torch.long, device=device),
            marks=torch.as_tensor(self._marks.copy(), dtype=torch.long, device=device),
            eps=torch.as_tensor(self._eps.copy(), dtype=torch.long, device=device),
            deterministic=torch.as_tensor(self._det.copy(), dtype=torch.bool, device=device),
        )

    # ------------------------------------------------------------------ labels
    def label_bitmask(self, label: Label) -> int:
        """A label given as an int bitmask or as a collection of proposition names, as a bitmask."""
        if isinstance(label, (int, np.integer)) and not isinstance(label, bool):
            if not 0 <= label < 2 ** len(self._aps):
                raise UnknownPropositionError(
                    f"label bitmask {label} sets bits beyond the {len(self._aps)} propositions {list(self._aps)}."
                )
            return int(label)
        if isinstance(label, str):
            raise UnknownPropositionError(
                f"label {label!r} is a string; give a collection of proposition names such as {{{label!r}}}."
            )
        names = set(label)
        unknown = sorted(names - set(self._aps))
        if unknown:
            raise UnknownPropositionError(f"propositions {unknown} are not among the automaton's {list(self._aps)}.")
        return sum(1 << i for i, p in enumerate(self._aps) if p in names)

    def label_names(self, label: int) -> set[str]:
        """The proposition names set in a label bitmask."""
        return {p for i, p in enumerate(self._aps) if label >> i & 1}

    # ------------------------------------------------------------------ semantics
    def accepts(self, prefix: Sequence[Label], cycle: Sequence[Label]) -> bool:
        """Whether the automaton accepts the ultimately periodic word ``prefix · cycle^ω``.

        Args:
            prefix: labels read first (bitmasks or collections of proposition names).
            cycle: labels repeated forever; must not be empty.
        """
        if len(cycle) == 0:
            raise ValueError("cycle must hold at least one label: the word prefix·cycle^ω is infinite.")
        word = [self.label_bitmask(x) for x in list(prefix) + list(cycle)]
        n, loop = len(word), len(prefix)

        def node(q: int, i: int) -> int:
            return q * n + i

        start = node(self._initial, 0)
        seen = {start}
        todo = [start]
        edges: list[tuple[int, int, int]] = []
        while todo:
            v = todo.pop()
            q, i = divmod(v, n)
            nxt = i + 1 if i + 1 < n else loop
            targets = [(node(int(self._delta[q, word[i]]), nxt), int(self._marks[q, word[i]]))]
            targets += [(node(int(d), i), 0) for d in self._eps[q] if d >= 0]
            for w, m in targets:
                edges.append((v, w, m))
                if w not in seen:
                    seen.add(w)
                    todo.append(w)
        ids = {v: k for k, v in enumerate(sorted(seen))}
        _, good = accepting_sccs([(ids[a], ids[b], m) for a, b, m in edges], len(ids), self._num_sets)
        return bool(good)

    # ------------------------------------------------------------------ display
    def degeneralize(self) -> LDGBA:
        """The same language with one acceptance set: the sets are waited for in turn (round robin).

        Translation keeps the acceptance generalized, which the ``frontier`` reward uses. The ``accepting``
        and ``redesign`` rewards pay per marked transition: for ``GF a & GF b`` a one-state generalized
        automaton pays ``accepting`` on every ``a`` and never pays ``redesign`` (``q' == q``). Its
        degeneralization is the automaton of the paper, ``q0 -a-> q1``, ``q1 -b-> q0`` accepting (which of
        ``a`` and ``b`` is waited for first follows Spot's numbering of the sets).

        Examples:
            >>> from torchrl_ltl.automata import LDGBA
            >>> task2 = LDGBA.from_ltl("GF(a & F b) & G !c")
            >>> task2.num_states, task2.num_sets
            (2, 2)
            >>> paper = task2.degeneralize()
            >>> paper.num_states, paper.num_sets, paper.sink
            (3, 1, 2)
            >>> paper.accepts([], [{"a"}, {"b"}]), paper.accepts([], [{"a"}])
            (True, False)
        """
        if self._num_sets == 1:
            return self
        from ._degen import degeneralized_tables

        tables = degeneralized_tables(
            self._aps, self._delta, self._marks, self._eps, self._det, self._initial, self._num_sets, self._sink
        )
        return LDGBA._from_class_tables(tables, formula=self.formula)

    def to_spot(self):
        """The automaton as a ``spot.twa_graph``, ε-jumps folded into the labelled edges that follow them.

        Examples:
            >>> import spot
            >>> from torchrl_ltl.automata import LDGBA
            >>> spot.are_equivalent(LDGBA.from_ltl("FG a | GF b").to_spot(), spot.formula("FG a | GF b"))
            True
        """
        from ._hoa import folded_twa

        return folded_twa(self._aps, self._delta, self._marks, self._eps, self._initial, self._num_sets, self.formula)

    def to_hoa(self) -> str:
        """HOA v1 text (transition-based generalized Büchi), ε-jumps folded into the following edges as Owl does.

        Spot, Owl and other tools read it; state ids are this automaton's (the sink included).

        Examples:
            >>> from torchrl_ltl.automata import LDGBA
            >>> print(LDGBA.from_ltl("G a").to_hoa().splitlines()[0])
            HOA: v1
        """
        return self.to_spot().to_str("hoa") + "\n"

    def to_dot(self) -> str:
        """Graphviz DOT text: deterministic-part states double-circled, the sink grey, ε-jumps dashed.

        Examples:
            >>> from torchrl_ltl.automata import LDGBA
            >>> dot = LDGBA.from_ltl("FG a").to_dot()
            >>> dot.startswith("digraph"), "style=dashed" in dot
            (True, True)
        """
        from ._dot import ldgba_dot

        return ldgba_dot(self._aps, self._delta, self._marks, self._eps, self._det, self._initial, self._sink,
                         title=self.formula)  # fmt: skip

    def summary(self) -> str:
        """A few lines: formula, propositions, sizes, parts, sink."""
        det = int(self._det.sum())
        lines = [
            f"LDGBA for {self.formula}" if self.formula else "LDGBA",
            f"  propositions : {', '.join(self._aps) or '(none)'}",
            f"  states       : {self.num_states} ({det} deterministic, {self.num_states - det} initial)",
            f"  accept sets  : {self._num_sets}",
            f"  ε-jumps      : {int((self._eps >= 0).sum())} (at most {self.num_eps} per state)",
            f"  initial      : {self._initial}",
            f"  sink         : {self._sink}",
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"LDGBA(aps={list(self._aps)}, num_states={self.num_states}, num_sets={self._num_sets}, "
            f"num_eps={self.num_eps}, initial={self._initial}, sink={self._sink})"
        )
