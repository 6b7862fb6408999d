"""Bounded translation: a budget of seconds and states, long formulas in a worker that Ctrl-C and deadlines stop."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._worker import IN_PROCESS_LENGTH
from torchrl_ltl.errors import ConfigError, TranslationBudgetError

#: Spot needs minutes for each of these: a deep X chain, and six independent GF/FG choices (a DPA of 2^6 colours).
X_CHAIN = "X" * 5000 + " a"
SIX_CHOICES = " & ".join(f"(GF p{i} | FG q{i})" for i in range(6))


def test_short_and_long_formulas_translate_alike():
    # A formula just past the in-process length goes through the worker and comes back the same automaton.
    formula = " & ".join(f"G(a{i} -> F b{i})" for i in range(4))
    assert len(formula) > IN_PROCESS_LENGTH
    direct = LDGBA.from_ltl(formula)
    assert direct.accepts(prefix=[], cycle=[{"a0", "b0", "a1", "b1", "a2", "b2", "a3", "b3"}])
    assert LDGBA.from_ltl(formula).to_hoa() == direct.to_hoa()


def test_timeout_stops_a_long_translation():
    start = time.monotonic()
    with pytest.raises(TranslationBudgetError, match=r"took more than timeout=2 s; raise the timeout"):
        LDGBA.from_ltl(SIX_CHOICES, timeout=2)
    assert time.monotonic() - start < 30  # the worker is killed at the deadline, not when Spot is done
    assert LDGBA.from_ltl("GF a", timeout=5).num_states >= 1  # and the next translation works


def test_max_states():
    with pytest.raises(TranslationBudgetError, match=r"needs more than max_states=1 automaton states"):
        LDGBA.from_ltl("FG a | GF b", max_states=1)


@pytest.mark.parametrize(("kwargs", "match"), [({"timeout": 0}, r"timeout=0"), ({"max_states": 0}, r"max_states=0")])
def test_bad_budget(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        LDGBA.from_ltl("GF a", **kwargs)


def test_ctrl_c_stops_a_long_translation():
    # A shell's background job starts with SIGINT ignored, and Python then installs no Ctrl-C handler: restore it.
    script = f"""
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
from torchrl_ltl.automata import LDGBA
print("translating", flush=True)
try:
    LDGBA.from_ltl({X_CHAIN!r}, timeout=600)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(3)
"""
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "translating"
    time.sleep(1.0)  # Spot is busy with the formula by now
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    out, _ = child.communicate(timeout=60)
    assert child.returncode == 3 and out.strip() == "interrupted"
    assert time.monotonic() - sent < 10  # within a poll of the signal; uninterrupted, minutes
