"""Exception types: one per kind of bad input.

Every exception is a :class:`ValueError` (so ``except ValueError`` keeps working) and derives from
:class:`TorchRLLTLError`, whose message always names the offending value and says how to fix it.
"""

from __future__ import annotations

__all__ = [
    "TorchRLLTLError",
    "LTLSyntaxError",
    "HOAParseError",
    "UnknownPropositionError",
    "TooManyPropositionsError",
    "TranslationBudgetError",
    "AutomatonStructureError",
    "MalformedMapError",
    "ProbabilityError",
    "ShapeError",
    "ConfigError",
    "NoParentEnvError",
]


class TorchRLLTLError(ValueError):
    """Base class of every bad-input error raised by torchrl_ltl."""


class LTLSyntaxError(TorchRLLTLError):
    """An LTL formula that does not parse; the message shows the formula with a caret under the error."""


class HOAParseError(TorchRLLTLError):
    """HOA text that does not parse or describes something we cannot use; the message names the line."""


class UnknownPropositionError(TorchRLLTLError):
    """An atomic proposition used by a formula or automaton is missing from the given list or the world."""


class TooManyPropositionsError(TorchRLLTLError):
    """More than 16 atomic propositions: the label alphabet 2^|AP| would not fit a lookup table."""


class TranslationBudgetError(TorchRLLTLError):
    """An LTL translation that needs more seconds or automaton states than its budget allows."""


class AutomatonStructureError(TorchRLLTLError):
    """Tables that do not form a valid LDGBA (wrong shapes, out-of-range states, broken invariants)."""


class MalformedMapError(TorchRLLTLError):
    """A grid-world map string or legend that cannot be turned into a world."""


class ProbabilityError(TorchRLLTLError):
    """A probability table with negative entries or rows that do not sum to 1."""


class ShapeError(TorchRLLTLError):
    """A tensor whose shape does not match the model it belongs to."""


class ConfigError(TorchRLLTLError):
    """A configuration value (recipe, transform or module argument) outside its valid range."""


class NoParentEnvError(ConfigError):
    """A transform used outside a ``TransformedEnv`` where it needs its env's specs or data; says what to pass."""
