"""LTL -> LDGBA: the automaton object, its tables, and translation from LTL with Spot.

Examples:
    >>> from torchrl_ltl.automata import LDGBA
    >>> aut = LDGBA.from_ltl("GF(a & F b) & G !c")
    >>> t = aut.to_tensors()
    >>> t.delta.shape, t.eps.shape
    (torch.Size([2, 8]), torch.Size([2, 0]))
"""

from __future__ import annotations

from ._worker import start_translation_worker
from .label_projection import LabelProjection
from .ldgba import LDGBA, MAX_PROPOSITIONS, LDGBATensors
from .paper import AUTHORS_AUTOMATA, authors_automaton
from .product_tables import REWARD_MODES, ProductTables, extended_state, product_tables

__all__ = [
    "LDGBA",
    "LDGBATensors",
    "MAX_PROPOSITIONS",
    "LabelProjection",
    "ProductTables",
    "extended_state",
    "product_tables",
    "REWARD_MODES",
    "AUTHORS_AUTOMATA",
    "authors_automaton",
    "start_translation_worker",
]
