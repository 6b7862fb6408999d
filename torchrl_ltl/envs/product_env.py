"""Product envs in one call: a world, the product with its task automaton and the agent's memories.

``make_product_env`` builds the single-agent stack on a PL-POMDP, ``make_warehouse_env`` the two-agent warehouse
(every transform on the per-agent keys under ``"agents"``).
"""

from __future__ import annotations

import torch
from torchrl.envs import Compose, InitTracker

from ..automata import LDGBA, LabelProjection
from ..defaults import (
    DEFAULT_HISTORY_SIZE,
    DEFAULT_OBS_WINDOW,
    DEFAULT_REWARD,
    DEFAULT_REWARD_MODE,
    DEFAULT_WINDOW_OF,
)
from ..errors import ConfigError
from ..modules.recurrent_q_net import memory_primer
from ..transforms import AutomatonHistory, LabelHistory, LDGBAProduct, ObservationWindow, PartnerMessage, PreviousAction
from .gridworld import GridWorld
from .plpomdp import PLPOMDP
from .plpomdp_env import PLPOMDPEnv
from .row_reset import RowResetEnv
from .warehouse import WAREHOUSE_MAX_STEPS, Warehouse, warehouse_automaton
from .warehouse_env import AGENTS, WarehouseEnv

__all__ = ["HISTORY_KINDS", "WINDOW_CONTENTS", "make_product_env", "make_warehouse_env"]

#: ``"q"``: automaton states (agent aware of the task); ``"label"``: received labels (agent unaware);
#: ``None``: no history (the observation-only baselines).
HISTORY_KINDS = ("q", "label", None)

#: What the observation window holds, and its key: the features (float ``[N, j + 1, F]``) or the
#: observation ids (long ``[N, j + 1]``, a tenth of the bytes at ``F = 20``; the Q-network looks the
#: features up, see :func:`~torchrl_ltl.modules.make_q_actor`'s ``observation_features``).
WINDOW_CONTENTS = {"observation": "observation_window", "observation_index": "observation_index_window"}


def make_product_env(
    model: PLPOMDP | GridWorld,
    task: str | LDGBA,
    *,
    num_envs: int,
    obs_window: int = DEFAULT_OBS_WINDOW,
    history: str | None = "q",
    history_size: int | None = None,
    reward: float = DEFAULT_REWARD,
    reward_mode: str = DEFAULT_REWARD_MODE,
    epsilon: str = "action",
    epsilon_prob: float | None = None,
    terminate_on_sink: bool = True,
    max_steps: int | None = None,
    padding: str = "same",
    previous_action: bool = False,
    window_of: str = DEFAULT_WINDOW_OF,
    memory: tuple[int, int] | None = None,
    seed: int | None = None,
    device: torch.device | str = "cpu",
) -> RowResetEnv:
    """``RowResetEnv(PLPOMDPEnv, Compose(LDGBAProduct, [PreviousAction], ObservationWindow, <history>, [memory]))``.

    ``<history>`` is :class:`AutomatonHistory` or :class:`LabelHistory`. The order matters and is fixed here:
    the product first (it writes ``q`` and the ε-step flag the memories read). :class:`RowResetEnv` is a
    ``TransformedEnv`` whose auto-resets redraw only the rows that end.

    Args:
        model: the world: a :class:`~torchrl_ltl.envs.PLPOMDP` or a :class:`~torchrl_ltl.envs.GridWorld`.
        task: an LTL formula over the world's propositions (translated with
            ``LDGBA.from_ltl(task, aps=model.aps)``) or an :class:`~torchrl_ltl.automata.LDGBA`.
        num_envs: batch size.
        obs_window: observation window length ``j + 1``.
        history: ``"q"``, ``"label"`` or ``None`` (see :data:`HISTORY_KINDS`). With the frontier reward on
            an automaton with several acceptance sets, the q history records ``q`` and the visited sets
            (see :class:`AutomatonHistory`).
        history_size: ``k`` (default 3); not accepted with ``history=None``.
        reward, reward_mode, epsilon, epsilon_prob, terminate_on_sink: see :class:`LDGBAProduct`.
        max_steps: episode length in world moves (ε-steps do not count); ``None`` for no time limit.
        padding: window padding at reset, see :class:`ObservationWindow`.
        previous_action: window the observation with the last world move appended
            (:class:`PreviousAction`, ``"observation_and_action"``) instead of the observation alone
            (``window_of="observation"`` only).
        window_of: what the window holds (:data:`WINDOW_CONTENTS`): ``"observation"``, the features, as
            ``"observation_window"`` float ``[N, obs_window, F]``; or ``"observation_index"``, the
            observation ids, as ``"observation_index_window"`` long ``[N, obs_window]``
            (``padding="same"`` only). The ids are the same information in fewer bytes: each step and
            each reset writes a window, and replay buffers store two per transition; the features are
            ``model.features[ids]``, which a Q-network looks up
            (``make_q_actor(..., observation_features=model.features)``).
        memory: ``(memory_layers, memory_hidden)`` of a :class:`~torchrl_ltl.modules.RecurrentQNet` that acts
            in this env: :class:`~torchrl.envs.InitTracker` (``"is_init"``) and the primer of its state
            (:func:`~torchrl_ltl.modules.memory_primer`), so that the state travels with each step and restarts
            at each reset. ``None`` (default): no memory state. With it, auto-resets take TorchRL's path.
        seed: seed of the world's generator.
        device: where the tensors live.

    Examples:
        >>> from torchrl_ltl.automata import LDGBA
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> gf_a = LDGBA(["a"], [[0, 0]], [[0, 1]])
        >>> env = make_product_env(paper_gridworld("goal"), gf_a, num_envs=8, max_steps=500, seed=0)
        >>> td = env.reset()
        >>> td["observation_window"].shape, td["q_history"].shape, td["action_mask"].shape
        (torch.Size([8, 5, 20]), torch.Size([8, 3]), torch.Size([8, 4]))
    """
    if isinstance(model, GridWorld):
        model = model.model
    if not isinstance(model, PLPOMDP):
        raise ConfigError(
            f"make_product_env: model must be a PLPOMDP or a GridWorld, got {type(model).__name__}; build one with "
            "GridWorld(map_string, legend), paper_gridworld(...) or office_model(...)."
        )
    if history not in HISTORY_KINDS:
        raise ConfigError(f"make_product_env: history={history!r} is not one of {list(HISTORY_KINDS)}.")
    if history is None and history_size is not None:
        raise ConfigError(
            f"make_product_env: history_size={history_size!r} given with history=None; pass history='q' or "
            "'label', or drop history_size."
        )
    history_size = DEFAULT_HISTORY_SIZE if history_size is None else history_size
    if window_of not in WINDOW_CONTENTS:
        raise ConfigError(f"make_product_env: window_of={window_of!r} is not one of {list(WINDOW_CONTENTS)}.")
    if window_of == "observation_index" and previous_action:
        raise ConfigError(
            "make_product_env: previous_action=True with window_of='observation_index': a window of observation ids "
            "has no room for the moves; pass window_of='observation' or previous_action=False."
        )
    if window_of == "observation_index" and padding != "same":
        raise ConfigError(
            f"make_product_env: padding={padding!r} with window_of='observation_index': a window of observation "
            "ids pads with the first observation only; pass padding='same' or window_of='observation'."
        )
    ldgba = _automaton(task, model)
    LabelProjection(model.aps, ldgba.aps)  # every proposition of the task is one the world labels, or it says which
    product = LDGBAProduct(
        ldgba,
        reward=reward,
        reward_mode=reward_mode,
        epsilon=epsilon,
        epsilon_prob=epsilon_prob,
        terminate_on_sink=terminate_on_sink,
    )
    moves = [PreviousAction(model.num_actions)] if previous_action else []
    window_in = moves[0].out_key if moves else window_of
    window = ObservationWindow(obs_window, in_key=window_in, out_key=WINDOW_CONTENTS[window_of], padding=padding)
    transforms = [product, *moves, window]
    if history == "q":
        # With several acceptance sets the frontier's progress is part of the automaton state the agent knows.
        visited_key = "visited" if product.tables.num_visited > 1 else None
        transforms.append(AutomatonHistory(history_size, visited_key=visited_key))
    elif history == "label":
        transforms.append(LabelHistory(history_size))
    if memory is not None:
        if not isinstance(memory, (tuple, list)) or len(memory) != 2:
            raise ConfigError(
                f"make_product_env: memory={memory!r} must be (memory_layers, memory_hidden), the sizes of the "
                "RecurrentQNet's memory LSTM, or None."
            )
        transforms += [InitTracker(), memory_primer(*memory)]
    base = PLPOMDPEnv(model, num_envs=num_envs, max_steps=max_steps, device=device, seed=seed)
    return RowResetEnv(base, Compose(*transforms))


def _automaton(task: str | LDGBA, model: PLPOMDP) -> LDGBA:
    if isinstance(task, LDGBA):
        return task
    if not isinstance(task, str):
        raise ConfigError(
            f"make_product_env: task must be an LTL formula string or an LDGBA, got {type(task).__name__}."
        )
    return LDGBA.from_ltl(task, aps=model.aps)


def make_warehouse_env(
    num_envs: int,
    *,
    task: str | LDGBA | None = None,
    obs_window: int = DEFAULT_OBS_WINDOW,
    history_size: int = DEFAULT_HISTORY_SIZE,
    reward: float = DEFAULT_REWARD,
    reward_mode: str = DEFAULT_REWARD_MODE,
    epsilon: str = "action",
    epsilon_prob: float | None = None,
    terminate_on_sink: bool = True,
    max_steps: int | None = WAREHOUSE_MAX_STEPS,
    world: Warehouse | None = None,
    seed: int | None = None,
    device: torch.device | str = "cpu",
) -> RowResetEnv:
    """The paper's two-agent warehouse, ready for decentralised DQN with q-state messages.

    ``RowResetEnv(WarehouseEnv, Compose(LDGBAProduct, ObservationWindow, AutomatonHistory,
    PartnerMessage))``, every transform on the per-agent keys under ``"agents"`` (agent dim after the
    batch dim); auto-resets redraw only the rows that end, as in :func:`make_product_env`. One
    :class:`LDGBAProduct` runs both agents' automata along the agent dim (the same task for both; each
    reads only its own labels), adds each agent's task reward to its own ``("agents", "reward")`` and ends
    the shared episode when either automaton enters its rejecting sink.
    Each agent keeps its own observation window and q history; :class:`PartnerMessage` hands each agent
    the other's q history. Keys (``N`` = ``num_envs``, 2 agents, ``A + E`` actions per agent):

    * ``("agents", "observation_window")`` float ``[N, 2, obs_window, 16]``;
    * ``("agents", "q")`` long ``[N, 2]``, ``("agents", "q_history")`` and
      ``("agents", "partner_q_history")`` long ``[N, 2, history_size]`` (``-1`` in unfilled slots);
    * ``("agents", "action_mask")`` bool ``[N, 2, A + E]``, ``("agents", "accepting")`` bool
      ``[N, 2, 1]``, ``("agents", "epsilon_step")`` bool ``[N, 2]`` (and ``("agents", "visited")`` with
      the frontier reward on a multi-set automaton);
    * input ``("agents", "action")`` long ``[N, 2]``; output ``("agents", "reward")`` ``[N, 2, 1]``;
    * the world's ``("agents", "observation" | "observation_index" | "label" | "state" | "box")`` (the
      last two privileged: for :class:`~torchrl_ltl.evaluation.JointOraclePolicy` and evaluation only);
    * shared ``"done"``, ``"terminated"``, ``"truncated"`` ``[N, 1]`` at the root.

    Args:
        num_envs: batch size ``N``.
        task: ``None`` (default) for the paper's two-state ``GF(a & F b)``
            (:func:`~torchrl_ltl.envs.warehouse_automaton`), an LTL formula over ``a`` and ``b``
            (translated with :meth:`LDGBA.from_ltl <torchrl_ltl.automata.LDGBA.from_ltl>`) or an LDGBA.
        obs_window: observation window length ``j + 1``.
        history_size: ``k``, the length of the q history and of the message.
        reward, reward_mode, epsilon, epsilon_prob, terminate_on_sink: see :class:`LDGBAProduct`;
            on the paper's two-state automaton ``"frontier"``, ``"accepting"`` and ``"redesign"`` pay alike.
        max_steps: episode length (the paper's 300); ``None`` for no time limit.
        world: the warehouse (default the paper's map).
        seed: seed of the world's generator.
        device: where the tensors live.

    Raises:
        ConfigError: a task of another type, or a reward mode under which the task's automaton never pays
            (Spot's one-state ``GF(a & F b)`` with ``"redesign"``: use ``"frontier"`` or ``task=None``);
            and the errors of the env and the transforms.
        UnknownPropositionError: a formula over propositions other than ``a`` and ``b``.

    Examples:
        >>> env = make_warehouse_env(4, seed=0)
        >>> td = env.reset()
        >>> td["agents", "observation_window"].shape, td["agents", "q_history"].shape
        (torch.Size([4, 2, 5, 16]), torch.Size([4, 2, 3]))
        >>> bool((td["agents", "partner_q_history"] == td["agents", "q_history"].flip(1)).all())
        True
    """
    base = WarehouseEnv(num_envs, max_steps=max_steps, device=device, seed=seed, world=world)
    if task is None:
        ldgba = warehouse_automaton()
    elif isinstance(task, LDGBA):
        ldgba = task
    elif isinstance(task, str):
        ldgba = LDGBA.from_ltl(task, aps=base.aps)
    else:
        raise ConfigError(
            f"make_warehouse_env: task must be None (the paper's GF(a & F b)), an LTL formula string or an "
            f"LDGBA, got {type(task).__name__}."
        )
    LabelProjection(base.aps, ldgba.aps)  # every proposition of the task is one the world labels, or it says which
    product = LDGBAProduct(
        ldgba,
        reward=reward,
        reward_mode=reward_mode,
        epsilon=epsilon,
        epsilon_prob=epsilon_prob,
        terminate_on_sink=terminate_on_sink,
        **{f"{name}_key": (AGENTS, name) for name in _PRODUCT_KEYS},
    )
    if not bool((product.tables.reward != 0).any()):
        raise ConfigError(
            f"make_warehouse_env: reward_mode={reward_mode!r} never pays on this automaton "
            f"({ldgba.num_states} states, {ldgba.num_sets} acceptance sets: no rewarded transition), so the "
            "agents could learn nothing. Spot's GF(a & F b) is one state with two sets: use "
            "reward_mode='frontier' with it, or task=None (the paper's two-state automaton) for 'redesign'."
        )
    transforms = Compose(
        product,
        ObservationWindow(obs_window, (AGENTS, "observation"), (AGENTS, "observation_window")),
        AutomatonHistory(
            history_size,
            (AGENTS, "q"),
            (AGENTS, "q_history"),
            visited_key=(AGENTS, "visited") if product.tables.num_visited > 1 else None,
        ),
        PartnerMessage((AGENTS, "q_history"), (AGENTS, "partner_q_history")),
    )
    return RowResetEnv(base, transforms)


# LDGBAProduct's keys (``<name>_key``), each under the agent group with its default name.
_PRODUCT_KEYS = ("label", "action", "q", "visited", "action_mask", "accepting", "epsilon_step", "hold", "reward")
