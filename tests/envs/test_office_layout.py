"""The office table as data: the paper's wall codes, rooms, observations, motion model, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from torchrl_ltl.envs._office_layout import (
    DIRECTIONS,
    ELEMENT_CODES,
    ELEMENTS,
    OBSERVATION_DIRECTIONS,
    OFFICE_APS,
    OFFICE_LAYOUT,
    OfficeLayout,
)
from torchrl_ltl.errors import ConfigError, MalformedMapError, ProbabilityError

# Typed again from the authors' office code, not copied from the module, so a typo in either shows.
PAPER_TABLE = [
    "WWDN WHDD WWDD WDWD",
    "WWDW HHDD WWWD DWWW",
    "WWDW HHWD WWDW WHWD",
    "WWDN HWHD WWHH HWWH",
]
L = OFFICE_LAYOUT


def _nwse(cell: int) -> tuple[str, ...]:
    return tuple(ELEMENTS[L.elements[cell, DIRECTIONS.index(d)]] for d in OBSERVATION_DIRECTIONS)


def test_wall_codes_are_the_papers_table():
    decoded = [" ".join("".join(ELEMENT_CODES[e] for e in L.elements[r * 4 + c]) for c in range(4)) for r in range(4)]
    assert decoded == PAPER_TABLE


def test_thirteen_four_direction_observations_with_the_papers_aliasing():
    assert L.num_observations("four_direction") == 13
    index = [L.four_direction_index(cell) for cell in range(16)]
    groups = {}
    for cell, o in enumerate(index):
        groups.setdefault(o, []).append(L.cell_coords(cell))
    shared = sorted(g for g in groups.values() if len(g) > 1)
    assert shared == [[(0, 0), (3, 0)], [(1, 0), (2, 0), (2, 2)]]
    assert index[0] == 0 and sorted(set(index)) == list(range(13))  # numbered by first appearance


def test_rooms_match_the_papers_description():
    cell = {name: L.resolve_cell(name) for name in L.rooms}
    assert set(cell) == set(OFFICE_APS)
    for window_office in ("a", "d"):
        assert "window" in _nwse(cell[window_office])
    assert _nwse(cell["b"]) == _nwse(cell["c"]) == ("wall", "wall", "wall", "door")
    windows = {c for c in range(16) if "window" in _nwse(c)}
    assert windows == {cell["a"], cell["d"]}
    # every room is reachable from b without crossing S (so Task 1 is feasible), and S is reachable at all
    reach, frontier = {cell["b"]}, [cell["b"]]
    while frontier:
        here = frontier.pop()
        for there in L.neighbours[here]:
            if int(there) not in reach and int(there) != cell["S"]:
                reach.add(int(there))
                frontier.append(int(there))
    assert {cell[n] for n in OFFICE_APS if n != "S"} <= reach
    assert (L.neighbours == cell["S"]).any()


def test_labels_are_one_bit_per_room_in_aps_order():
    for cell in range(16):
        room = L.room_of(cell)
        assert L.labels[cell] == (0 if room is None else 1 << OFFICE_APS.index(room))
    assert sorted(L.labels[L.labels > 0].tolist()) == [1 << i for i in range(len(OFFICE_APS))]


def test_open_directions_are_symmetric_and_stay_on_the_grid():
    opposite = {0: 1, 1: 0, 2: 3, 3: 2}
    assert L.on_border.sum() == 16 and L.on_border[0].tolist() == [True, False, False, True]
    assert L.open_directions.sum() == 30  # 15 passable edges, each seen from both sides
    for cell in range(16):
        for d in range(4):
            n = int(L.neighbours[cell, d])
            if L.open_directions[cell, d]:
                assert n != cell and L.neighbours[n, opposite[d]] == cell
                assert ELEMENTS[L.elements[cell, d]] in ("hallway", "door")
            else:
                assert n == cell


def test_one_direction_items_give_the_papers_seven_observations():
    M = L.observation_matrix("one_direction")
    assert M.shape == (16, 7) and np.allclose(M.sum(1), 1.0)
    assert set(np.flatnonzero(M.sum(0))) == set(range(7))  # hallway, wall, door, window, table, paint, flower
    for office in ("b", "c"):  # the paper: wall 50 %, table 25 %, door 25 %
        row = M[L.resolve_cell(office)]
        assert {ELEMENTS[o]: p for o, p in enumerate(row) if p} == {"wall": 0.5, "table": 0.25, "door": 0.25}
    hallway_cells = [c for c in range(16) if (L.elements[c] == ELEMENTS.index("hallway")).any()]
    assert sum(M[c, ELEMENTS.index("paint")] > 0 for c in hallway_cells) >= 2  # "multiple paints" in the hallway
    # items only replace walls: the passable structure is unchanged
    assert (np.isin(L.elements_with_items, [0, 2]) == L.open_directions).all()


def test_observation_features():
    four = L.observation_features("four_direction")
    assert four.shape == (13, 16) and four.dtype == np.float32
    assert np.allclose(four.reshape(13, 4, 4).sum(-1), 1.0)  # one element per direction
    assert len({tuple(r) for r in four}) == 13
    for cell in (0, 4, 5, 15):
        names = [ELEMENTS[int(np.argmax(f))] for f in four[L.four_direction_index(cell)].reshape(4, 4)]
        assert tuple(names) == _nwse(cell)
    assert np.array_equal(L.observation_features("one_direction"), np.eye(7, dtype=np.float32))
    four_matrix = L.observation_matrix("four_direction")
    assert np.array_equal(four_matrix.argmax(1), [L.four_direction_index(c) for c in range(16)])
    assert L.four_direction_lookup([1, 1, 1, 1]) == -1
    assert all(L.four_direction_lookup(L.elements[c]) == L.four_direction_index(c) for c in range(16))


@pytest.mark.parametrize("success", [0.9, 0.7, 1.0])
def test_motion_distribution(success):
    P = L.motion_distribution(success)
    assert P.shape == (16, 4, 5) and np.allclose(P.sum(-1), 1.0) and (P >= 0).all()
    for cell in range(16):
        opened = np.flatnonzero(L.open_directions[cell])
        for a in range(4):
            others = [d for d in opened if d != a]
            if a in opened:
                assert P[cell, a, a] == pytest.approx(success)
                expected_stay = 0.0 if others else 1.0 - success
            else:  # into a wall: stay with the success probability
                expected_stay = success
            assert P[cell, a, 4] == pytest.approx(expected_stay)
            for d in others:
                assert P[cell, a, d] == pytest.approx((1.0 - success) / len(others))
            assert (P[cell, a, [d for d in range(4) if d not in opened]] == 0).all()
    T = L.transition_matrix(success)
    assert np.allclose(T.sum(-1), 1.0)
    hallway = L.cell_index(1, 1)
    assert T[hallway, 1, L.cell_index(2, 1)] == pytest.approx(success)  # down


def test_resolve_cell():
    assert L.resolve_cell("Print") == L.cell_index(2, 2) == L.resolve_cell((2, 2)) == L.resolve_cell(10)
    for bad in ("kitchen", (4, 0), 16, -1, 1.5, True):
        with pytest.raises((ConfigError, MalformedMapError)):
            L.resolve_cell(bad)


@pytest.mark.parametrize(
    "rows, rooms, items, match",
    [
        (["WWDX"], {}, None, "codes 'WWDX'"),
        (["WWDW WWWW"], {}, None, "disagree"),  # right of (0,0) is a door, left of (0,1) a wall
        (["HWWW"], {}, None, "off the grid"),
        (["WWWW WWWW", "WWWW"], {}, None, "same cell count"),
        (["WWWW"], {"kitchen": [(0, 0)]}, None, "'kitchen'"),
        (["WWWW"], {"a": [(0, 0)], "b": [(0, 0)]}, None, "rooms 'a' and 'b'"),
        (["WWWW"], {"a": [(1, 0)]}, None, "outside"),
        (["WWWW"], {"a": []}, None, "no cells"),
        (["WWWN"], {}, {(0, 0, "left"): "table"}, "stand by a wall"),
        (["WWWW"], {}, {(0, 0, "north"): "table"}, "direction"),
        (["WWWW"], {}, {(0, 0, "up"): "sofa"}, "item"),
    ],
)
def test_bad_layouts_name_the_problem(rows, rooms, items, match):
    with pytest.raises(MalformedMapError, match=match):
        OfficeLayout(rows, rooms, items)


def test_bad_settings_and_probabilities():
    with pytest.raises(ConfigError, match="'two_direction'"):
        L.observation_matrix("two_direction")
    with pytest.raises(ProbabilityError, match="1.5"):
        L.motion_distribution(1.5)
