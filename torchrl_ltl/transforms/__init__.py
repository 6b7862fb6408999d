"""The product with the task automaton and the agent's memories, as TorchRL transforms.

``Labeller`` gives any env the labels of a PL-POMDP (label probabilities over named propositions);
``LDGBAProduct`` tracks the automaton state ``q`` and adds the ε-jump actions and the task reward;
``PreviousAction`` appends the last world move to the observation; ``ObservationWindow`` keeps the last
``j + 1`` observations; ``AutomatonHistory`` / ``LabelHistory`` keep FIFOs of the last ``k`` distinct
automaton states / received labels; ``PartnerMessage`` hands each agent its partner's history. Every
transform keeps its state in the tensordict. The whole stacks are built in one call by
:func:`torchrl_ltl.envs.make_product_env` and :func:`torchrl_ltl.envs.make_warehouse_env`.
"""

from __future__ import annotations

from .history import PAD_ID, AutomatonHistory, LabelHistory
from .labeller import Labeller, sample_labels
from .message import PartnerMessage
from .previous_action import PreviousAction
from .product import EPSILON_MODES, LDGBAProduct
from .window import PADDING_MODES, ObservationWindow

__all__ = [
    "AutomatonHistory",
    "EPSILON_MODES",
    "LDGBAProduct",
    "LabelHistory",
    "Labeller",
    "ObservationWindow",
    "PADDING_MODES",
    "PAD_ID",
    "PartnerMessage",
    "PreviousAction",
    "sample_labels",
]
