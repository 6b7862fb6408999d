"""Probability tables kept as a few ``(column, probability)`` pairs per row, for worlds too large to hold densely."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from ..errors import ProbabilityError, ShapeError

__all__ = ["IndexedNames", "LazyNames", "SparseTable"]


class SparseTable:
    """A table ``[*rows, n]`` of probability rows stored as ``K`` ``(column, probability)`` pairs per row.

    A grid world has at most a handful of successors (or observations) per row, so its ``[S, A, S]``
    transition table is held as ``index`` and ``probs`` of shape ``[S, A, K]``: ``K`` numbers per row
    instead of ``S``. This fixed-width layout (rather than CSR) is what the consumers want: the
    sampler's inverse-CDF tables and value iteration both gather ``K`` entries per row with one tensor op.

    The table is canonical on construction: per row, the columns of positive probability come first, each
    once (duplicates summed in their given order), in increasing column order; the remaining slots are
    padding of probability 0 and column 0; ``K`` is the largest support of any row. So the same rows give
    the same ``index`` and ``probs``, bit for bit, whether they came from a dense table or were built
    directly, and :class:`~torchrl_ltl.envs._sampling.CategoricalTable` builds the same draws from either.

    Args:
        index: long ``[*rows, K]`` column of each entry, in ``0..n-1``.
        probs: ``[*rows, K]`` probability of each entry (finite, ``>= 0``); stored as float64.
        num_columns: ``n``.

    Raises:
        ShapeError: mismatched shapes, a non-integer index or a column outside ``0..n-1``.
        ProbabilityError: a NaN, infinite or negative probability.

    Examples:
        >>> import torch
        >>> table = SparseTable(torch.tensor([[2, 0, 2], [1, 1, 1]]), torch.tensor([[0.25, 0.5, 0.25], [1.0, 0, 0]]), 3)
        >>> table.shape, table.width
        (torch.Size([2, 3]), 2)
        >>> table.index.tolist(), table.probs.tolist()
        ([[0, 2], [1, 0]], [[0.5, 0.5], [1.0, 0.0]])
        >>> table.to_dense().tolist()
        [[0.5, 0.0, 0.5], [0.0, 1.0, 0.0]]
        >>> SparseTable.from_dense(table.to_dense()).index.tolist()
        [[0, 2], [1, 0]]
    """

    __slots__ = ("_index", "_probs", "_num_columns")

    def __init__(self, index: Any, probs: Any, num_columns: int) -> None:
        index = torch.as_tensor(index)
        probs = torch.as_tensor(probs, dtype=torch.float64)
        if index.is_floating_point() or index.is_complex() or index.dtype == torch.bool:
            raise ShapeError(f"SparseTable: index must hold integer columns, got dtype {index.dtype}.")
        if index.shape != probs.shape or index.dim() < 2 or index.shape[-1] < 1:
            raise ShapeError(
                f"SparseTable: index and probs must share one shape [*rows, K] with K >= 1, got "
                f"{list(index.shape)} and {list(probs.shape)}."
            )
        if isinstance(num_columns, bool) or not isinstance(num_columns, int) or num_columns < 1:
            raise ShapeError(f"SparseTable: num_columns must be a positive int, got {num_columns!r}.")
        bad = ~torch.isfinite(probs) | (probs < 0)
        if bad.any():
            where = [int(i) for i in bad.nonzero()[0]]
            raise ProbabilityError(
                f"SparseTable: probs{where} = {probs[tuple(where)].item():g}; probabilities must be finite and >= 0."
            )
        outside = (probs > 0) & ((index < 0) | (index >= num_columns))
        if outside.any():
            where = [int(i) for i in outside.nonzero()[0]]
            raise ShapeError(
                f"SparseTable: index{where} = {int(index[tuple(where)])} is not a column 0..{num_columns - 1}."
            )
        index, probs = _canonical(index.long(), probs, num_columns)
        object.__setattr__(self, "_index", index)
        object.__setattr__(self, "_probs", probs)
        object.__setattr__(self, "_num_columns", num_columns)

    @classmethod
    def from_dense(cls, dense: torch.Tensor) -> SparseTable:
        """The rows of a dense ``[*rows, n]`` table (no copy of its zeros)."""
        dense = torch.as_tensor(dense, dtype=torch.float64)
        support = dense > 0
        width = max(int(support.sum(-1).max()), 1) if dense.numel() else 1
        # A stable sort puts each row's support first, in column order.
        order = torch.sort((~support).to(torch.int8), dim=-1, stable=True).indices[..., :width]
        return cls(order, torch.gather(dense, -1, order), dense.shape[-1])

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("SparseTable is immutable.")

    def __getstate__(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.__slots__}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)

    @property
    def index(self) -> torch.Tensor:
        """long ``[*rows, K]``: the column of each entry (padding slots hold column 0)."""
        return self._index

    @property
    def probs(self) -> torch.Tensor:
        """float64 ``[*rows, K]``: the probability of each entry (0 in padding slots)."""
        return self._probs

    @property
    def shape(self) -> torch.Size:
        """``[*rows, n]``, the shape of the dense table."""
        return torch.Size((*self._index.shape[:-1], self._num_columns))

    @property
    def width(self) -> int:
        """``K``, the largest number of columns of positive probability in any row."""
        return self._index.shape[-1]

    @property
    def nbytes(self) -> int:
        """Bytes held by ``index`` and ``probs``."""
        return self._index.nbytes + self._probs.nbytes

    def dim(self) -> int:
        """Number of dimensions of the dense table."""
        return self._index.dim()

    def dense_nbytes(self) -> int:
        """Bytes the table would need as a dense float64 tensor."""
        return 8 * self.shape.numel()

    def flat(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(index, probs)`` with the row dims flattened: ``[R, K]`` each."""
        return self._index.reshape(-1, self.width), self._probs.reshape(-1, self.width)

    def row_sums(self) -> torch.Tensor:
        """float64 ``[*rows]``: the total probability of each row."""
        return self._probs.sum(-1)

    def to_dense(self) -> torch.Tensor:
        """The dense float64 ``[*rows, n]`` table."""
        dense = torch.zeros(self.shape, dtype=torch.float64)
        return dense.scatter_add_(-1, self._index, self._probs)

    def __repr__(self) -> str:
        return f"SparseTable(shape={list(self.shape)}, width={self.width})"


def _canonical(index: torch.Tensor, probs: torch.Tensor, num_columns: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Each row's positive entries first, one per column in increasing order, duplicates summed in given order."""
    index = torch.where(probs > 0, index, num_columns)  # zero entries sort last, behind every real column
    index, order = torch.sort(index, dim=-1, stable=True)
    probs = probs.gather(-1, order)
    first = torch.ones_like(index, dtype=torch.bool)
    first[..., 1:] = index[..., 1:] != index[..., :-1]
    slot = first.cumsum(-1) - 1
    # scatter_add_ adds a row's entries in order, so repeated columns sum as a running loop would.
    merged = torch.zeros_like(probs).scatter_add_(-1, slot, probs)
    columns = torch.full_like(index, num_columns).scatter_(-1, slot, index)
    width = max(int((columns < num_columns).sum(-1).max()), 1) if columns.numel() else 1
    columns, merged = columns[..., :width], merged[..., :width]
    columns = columns.masked_fill_(columns >= num_columns, 0)
    return columns.contiguous(), merged.contiguous()


class LazyNames(Sequence):
    """Display names made on demand, so a world of a million states holds no million strings."""

    def __len__(self) -> int:
        raise NotImplementedError

    def name(self, i: int) -> str:
        raise NotImplementedError

    def __getitem__(self, i):
        if isinstance(i, slice):
            return tuple(self.name(j) for j in range(*i.indices(len(self))))
        n = len(self)
        if isinstance(i, bool) or not isinstance(i, int) or not -n <= i < n:
            raise IndexError(f"name index {i!r} out of range for {n} names.")
        return self.name(i % n)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, (LazyNames, tuple, list)):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def __hash__(self) -> int:
        return hash((type(self).__name__, len(self)))

    def __repr__(self) -> str:
        shown = ", ".join(repr(n) for n in self[:3])
        return f"{type(self).__name__}([{shown}, ...], len={len(self)})"


class IndexedNames(LazyNames):
    """``prefix0, prefix1, ...``: the default names of a sparse model's states, observations or actions.

    Examples:
        >>> names = IndexedNames("s", 1_000_000)
        >>> len(names), names[7], names[-1], names[:2]
        (1000000, 's7', 's999999', ('s0', 's1'))
    """

    def __init__(self, prefix: str, count: int) -> None:
        self.prefix, self.count = prefix, count

    def __len__(self) -> int:
        return self.count

    def name(self, i: int) -> str:
        return f"{self.prefix}{i}"
