"""The budget of a translation: seconds and automaton states, checked between its phases."""

from __future__ import annotations

import math
import time

from ..errors import ConfigError, TranslationBudgetError

__all__ = ["DEFAULT_MAX_STATES", "DEFAULT_SECONDS", "Budget"]

#: Wall seconds one translation may take (Owl's 785-formula corpus: median 2.4 ms, slowest half a second).
DEFAULT_SECONDS = 60.0
#: States the LDGBA (and every candidate built on the way) may have: each is a copy of the world in the product.
DEFAULT_MAX_STATES = 10_000


class Budget:
    """Seconds and states one translation may use; :meth:`check` raises once the seconds are spent.

    Examples:
        >>> budget = Budget("GF a", seconds=1.0, max_states=100)
        >>> budget.check(states=50)
        >>> budget.check(states=500)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.TranslationBudgetError: translating 'GF a' needs more than max_states=100 ...
    """

    def __init__(self, formula: str, *, seconds: float = DEFAULT_SECONDS, max_states: int = DEFAULT_MAX_STATES) -> None:
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not seconds > 0 or math.isnan(seconds):
            raise ConfigError(f"timeout={seconds!r}: expected a number of seconds > 0 (math.inf for no limit).")
        if isinstance(max_states, bool) or not isinstance(max_states, int) or max_states < 1:
            raise ConfigError(f"max_states={max_states!r}: expected an integer >= 1.")
        self.formula, self.seconds, self.max_states = formula, float(seconds), max_states
        self.deadline = time.monotonic() + self.seconds

    def check(self, states: int | None = None) -> None:
        if states is not None and states > self.max_states:
            raise self.too_many_states()
        if time.monotonic() > self.deadline:
            raise self.out_of_time()

    def remaining(self) -> float:
        return self.deadline - time.monotonic()

    def too_many_states(self) -> TranslationBudgetError:
        return TranslationBudgetError(
            f"translating {self._short()} needs more than max_states={self.max_states:,} automaton states; raise "
            "max_states (LDGBA.from_ltl(..., max_states=...)) or simplify the formula."
        )

    def out_of_time(self) -> TranslationBudgetError:
        return TranslationBudgetError(
            f"translating {self._short()} took more than timeout={self.seconds:g} s; raise the timeout "
            "(LDGBA.from_ltl(..., timeout=...)) or simplify the formula."
        )

    def _short(self) -> str:
        text = self.formula if len(self.formula) <= 80 else f"{self.formula[:77]}..."
        return repr(text)
