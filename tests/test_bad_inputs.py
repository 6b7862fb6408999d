"""Every case of the bad-input suite (tests/bad_inputs.py) raises its project exception with a message naming it."""

from __future__ import annotations

import pytest

from .bad_inputs import CASES


@pytest.mark.parametrize(("call", "error", "match"), [case[1:] for case in CASES], ids=[case[0] for case in CASES])
def test_bad_input_raises_a_project_exception(call, error, match):
    with pytest.raises(error, match=match):
        call()
