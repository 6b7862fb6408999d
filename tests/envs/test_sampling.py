"""CategoricalTable: exact inverse-CDF lookups, impossible outcomes never drawn, frequencies."""

from __future__ import annotations

import torch

from torchrl_ltl.envs._sampling import CategoricalTable

PROBS = torch.tensor(
    [
        [0.0, 0.3, 0.0, 0.7, 0.0],  # zeros before, between and after the support
        [0.0, 0.0, 0.0, 0.0, 1.0],  # a single outcome, last column
        [0.2, 0.2, 0.2, 0.2, 0.2],
    ],
    dtype=torch.float64,
)


def test_lookup_boundaries():
    table = CategoricalTable(PROBS)
    assert table.width == 5
    below_one = torch.nextafter(torch.tensor(1.0), torch.tensor(0.0))
    rows = torch.tensor([0, 0, 0, 0, 1, 1, 2, 2, 2])
    u = torch.tensor([0.0, 0.2999, 0.3001, below_one, 0.0, below_one, 0.0, 0.5, below_one])
    assert table.sample(rows, u).tolist() == [1, 1, 3, 3, 4, 4, 0, 2, 4]
    assert table.support(0) == ([1, 3], [torch.tensor(0.3).item(), 1 - torch.tensor(0.3).item()])


def test_single_outcome_rows_and_explicit_values():
    table = CategoricalTable(torch.eye(3)[[2, 0, 1]], values=torch.tensor([[5, 6, 7]] * 3))
    assert table.width == 1
    assert table.sample(torch.tensor([0, 1, 2, 0]), torch.rand(4)).tolist() == [7, 5, 6, 7]


def test_frequencies():
    table = CategoricalTable(PROBS)
    g = torch.Generator().manual_seed(0)
    n = 200_000
    rows = torch.arange(3).repeat_interleave(n)
    draws = table.sample(rows, torch.rand(3 * n, generator=g))
    counts = torch.bincount(rows * 5 + draws, minlength=15).reshape(3, 5).double()
    assert counts[PROBS == 0].sum() == 0
    # 6 binomial standard deviations: about 0.006 here.
    assert ((counts / n - PROBS).abs() <= 6 * (PROBS * (1 - PROBS) / n).sqrt() + 1e-9).all()


def test_one_row_tables_read_no_row_ids():
    """A one-row table (an initial distribution) draws without row ids, as it does with row 0 for every draw."""
    g = torch.Generator().manual_seed(1)
    wide = torch.rand(1, 100, generator=g, dtype=torch.float64)  # past 64 outcomes: binary search
    for probs in (torch.tensor([[0.0, 1.0, 0.0]]), PROBS[:1], PROBS[2:], wide / wide.sum()):
        table = CategoricalTable(probs)
        u = torch.rand(50, generator=g)
        reference = torch.tensor([table.support(0)[0][int((torch.tensor(table.support(0)[1]).cumsum(0) <= x).sum())]
                                  for x in u.tolist()])  # fmt: skip
        assert torch.equal(table.sample(None, u), reference)
        assert torch.equal(table.sample(torch.zeros(50, dtype=torch.long), u), reference)
