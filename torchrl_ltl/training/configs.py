"""The recipes' typed configs: every knob, its type, choices, default and valid range, in one place.

Each recipe's config is a dataclass registered in Hydra's :class:`~hydra.core.config_store.ConfigStore`
(:func:`register_configs`, run on import of :mod:`torchrl_ltl.training`): the experiment YAML files under
``recipes/config/`` start from it (``defaults: [dqn_schema, _self_]``), Hydra rejects a key the schema lacks
and a value of the wrong type or outside its choices, ``--cfg job`` prints the composed config, and
:func:`~torchrl_ltl.training.load_config` turns it into these objects after checking the ranges written in
each field's metadata (``low`` / ``high``) and each section's :meth:`check`.

A default is never restated here: the library's defaults (:mod:`torchrl_ltl.defaults`) and the networks'
own signatures are read. ``None`` means "the world's paper setting" where a comment says so.

Examples:
    >>> from omegaconf import OmegaConf
    >>> from torchrl_ltl.training import DQNConfig, load_config
    >>> cfg = OmegaConf.merge(OmegaConf.structured(DQNConfig), OmegaConf.from_dotlist(["optim.lr=3e-4"]))
    >>> config = load_config(cfg, DQNConfig)
    >>> config.optim.lr, config.env.reward_mode, config.network.kind
    (0.0003, <RewardMode.frontier: 'frontier'>, <QNetKind.dual_lstm: 'dual_lstm'>)
"""

from __future__ import annotations

import importlib.util
import inspect
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, ClassVar, Optional

from hydra.core.config_store import ConfigStore

from ..automata import AUTHORS_AUTOMATA, REWARD_MODES
from ..defaults import (
    DEFAULT_GAMMA,
    DEFAULT_HISTORY_SIZE,
    DEFAULT_OBS_WINDOW,
    DEFAULT_REWARD,
    DEFAULT_REWARD_MODE,
    DEFAULT_WINDOW_OF,
)
from ..envs import (
    DYNAMIC_MODELS,
    OBSERVATION_SETTINGS,
    OFFICE_TASKS,
    PAPER_GRIDWORLDS,
    WAREHOUSE_MAX_STEPS,
    WINDOW_CONTENTS,
)
from ..envs.warehouse import Warehouse
from ..errors import ConfigError
from ..modules import (
    HISTORY_READERS,
    PRIVILEGED_KEYS,
    Q_NET_KINDS,
    DualLSTMQNet,
    MessageDualLSTMQNet,
    RecurrentQNet,
    StateQNet,
    make_belief_qmdp_net,
)
from ..modules.baselines import CNNQNet, LSTMQNet, MLPQNet
from ..modules.history_encoder import HISTORY_ENCODINGS
from ..transforms import EPSILON_MODES
from .collectors import COLLECTOR_KINDS
from .exploration import EPSILON_SCHEDULES, EpsilonSchedule
from .loggers import LOGGER_BACKENDS, WANDB_MODES

# Hydra resolves the annotations of these dataclasses at runtime: keep them in the typing module's spelling.
# ruff: noqa: UP006, UP007, UP045

__all__ = [
    "AutomatonSource",
    "BulletOfficeConfig",
    "CheckpointConfig",
    "CollectorConfig",
    "DQNConfig",
    "EnvConfig",
    "EvalConfig",
    "ExplorationConfig",
    "ExperimentConfig",
    "LoggerConfig",
    "LossConfig",
    "NetworkConfig",
    "OFFICE",
    "OptimConfig",
    "OutputsConfig",
    "ReplayConfig",
    "WarehouseConfig",
    "WarehouseEnvConfig",
    "WarehouseNetworkConfig",
    "register_configs",
]

#: ``env.world`` of the 4x4 office (``office_model``); the other worlds are ``paper_gridworld``'s.
OFFICE = "office"


class _Choice(str, Enum):
    """A choice of a config key: compares, hashes and prints as its string value."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


def _choices(name: str, values: Iterable[str]) -> type[_Choice]:
    """The Enum of a config key's choices, built from the library's own list so that it is stated once."""
    return _Choice(name, {value: value for value in values}, module=__name__, qualname=name)


World = _choices("World", [*PAPER_GRIDWORLDS, OFFICE])
DynamicModel = _choices("DynamicModel", DYNAMIC_MODELS)
ObservationSetting = _choices("ObservationSetting", OBSERVATION_SETTINGS)
AutomatonSource = _choices("AutomatonSource", ["spot", "authors"])
RewardMode = _choices("RewardMode", REWARD_MODES)
EpsilonMode = _choices("EpsilonMode", EPSILON_MODES)
HistoryKind = _choices("HistoryKind", ["q", "label"])
WindowContents = _choices("WindowContents", WINDOW_CONTENTS)
QNetKind = _choices("QNetKind", Q_NET_KINDS)
HistoryEncoding = _choices("HistoryEncoding", HISTORY_ENCODINGS)
Schedule = _choices("Schedule", EPSILON_SCHEDULES)
LossFunction = _choices("LossFunction", ["l2", "smooth_l1", "l1"])
TargetUpdate = _choices("TargetUpdate", ["hard", "soft"])
LoggerBackend = _choices("LoggerBackend", LOGGER_BACKENDS)
WandbMode = _choices("WandbMode", WANDB_MODES)
PolicySource = _choices("PolicySource", ["model", "best", "checkpoint", "oracle"])
FinalPolicy = _choices("FinalPolicy", ["best", "last"])
CollectorKind = _choices("CollectorKind", COLLECTOR_KINDS)

_SEED_MAX = 2**32 - 1  # NumPy's global generator takes 32-bit seeds (seed_everything seeds it)


def knob(default: Any = None, *, low: float | None = None, high: float | None = None, open_low: bool = False,
         open_high: bool = False, factory: Any = None) -> Any:  # fmt: skip
    """A config field with its valid range in the metadata (checked by :func:`load_config`)."""
    metadata = {"low": low, "high": high, "open_low": open_low, "open_high": open_high}
    if factory is not None:
        return field(default_factory=factory, metadata=metadata)
    return field(default=default, metadata=metadata)


def default_of(function: Any, name: str) -> Any:
    """The default of ``function``'s keyword ``name``: a library default read where it is defined."""
    value = inspect.signature(function).parameters[name].default
    if value is inspect.Parameter.empty:
        raise TypeError(f"{function.__qualname__} has no default for {name!r}")
    return list(value) if isinstance(value, tuple) else value


def _list_default(function: Any, name: str) -> Any:
    return lambda: list(default_of(function, name))


# ------------------------------------------------------------------------------------------------ sections
@dataclass
class EnvConfig:
    """World, task and memories of the single-agent DQN recipe (``env.*``)."""

    # paper_gridworld name: goal (go-to-goal map) | task (Task 1/2 map) | task_dynamic; or office (the 4x4 office)
    world: World = World.task
    # office only: four_direction | one_direction; null for the grid worlds
    observation_setting: Optional[ObservationSetting] = None
    # task_dynamic only: suppress (the authors' code, which produced the paper's dynamic numbers) | swap (the
    # paper's text); null for the static worlds
    dynamic: Optional[DynamicModel] = None
    # a task of the world (goal: goal; task maps: task1, task2; office: task1 | task2) or an LTL formula
    task: str = "task2"
    # spot: LDGBA.from_ltl (Spot's LDGBA) | authors: the paper's hand-written automaton (task1, task2)
    automaton: AutomatonSource = AutomatonSource.spot
    reward: float = knob(DEFAULT_REWARD, low=0, open_low=True)  # reward of a rewarded automaton transition
    # frontier (each acceptance set once per round) | accepting (the paper's product reward) | redesign
    reward_mode: RewardMode = RewardMode(DEFAULT_REWARD_MODE)
    # action: ε-jumps are extra actions the agent learns | random: the env jumps at random with epsilon_prob
    epsilon: EpsilonMode = EpsilonMode.action
    epsilon_prob: Optional[float] = knob(None, low=0, high=1)  # epsilon=random only (paper 0.05)
    # q: automaton-state history (the agent knows the task) | label: label history (it does not) | null: none
    history: Optional[HistoryKind] = HistoryKind.q
    history_size: int = knob(DEFAULT_HISTORY_SIZE, low=1)  # k (paper: 3 for Task 2, 5 for Task 1)
    obs_window: int = knob(DEFAULT_OBS_WINDOW, low=1)  # j + 1, observations in the window (paper 5)
    # true: each window slot also holds the world move that led to it (one-hot; PreviousAction), so the agent can
    # dead-reckon where observations alias; false: observations only (the paper)
    previous_action: bool = False
    # observation: the window holds the features | observation_index: the observation ids (a tenth of the
    # bytes in the env and the replay buffer; the Q-network looks the features up)
    window_of: WindowContents = WindowContents(DEFAULT_WINDOW_OF)
    max_steps: Optional[int] = knob(None, low=1)  # world moves per episode; null: the paper's
    # the task's discount: what the oracle and the POMDP yardstick maximise, so every ratio_to_oracle and
    # discounted return is to it; null: the world's paper setting (go-to-goal 0.98, tasks and office 0.99)
    gamma: Optional[float] = knob(None, low=0, high=1, open_low=True, open_high=True)
    num_envs: int = knob(64, low=1)  # envs stepped together (paper 1): a batched call costs about one row's

    def check(self, prefix: str) -> None:
        if (self.world == "task_dynamic") != (self.dynamic is not None):
            raise ConfigError(
                f"{prefix}.dynamic={self.dynamic} with {prefix}.world={self.world}: task_dynamic needs "
                f"{prefix}.dynamic ({' or '.join(DYNAMIC_MODELS)}); the other worlds have static events (null)."
            )
        if not self.task:
            raise ConfigError(f"{prefix}.task='': expected a task name of the world or an LTL formula.")
        if self.automaton == "authors" and self.task not in AUTHORS_AUTOMATA:
            raise ConfigError(
                f"{prefix}.automaton=authors with {prefix}.task={self.task!r}: the authors' automata exist for "
                f"{sorted(AUTHORS_AUTOMATA)} only; use {prefix}.automaton=spot."
            )
        if self.epsilon == "action" and self.epsilon_prob is not None:
            raise ConfigError(
                f"{prefix}.epsilon_prob={self.epsilon_prob} applies only to {prefix}.epsilon=random (the env jumps "
                f"at random); with {prefix}.epsilon=action the agent chooses the ε-jumps. Set it to null."
            )
        if (self.world == OFFICE) != (self.observation_setting is not None):
            raise ConfigError(
                f"{prefix}.observation_setting={self.observation_setting} with {prefix}.world={self.world}: the "
                f"office needs one of {list(OBSERVATION_SETTINGS)}; the grid worlds have none (null)."
            )
        if self.world == OFFICE and self.task not in OFFICE_TASKS:
            raise ConfigError(
                f"{prefix}.task={self.task!r} with {prefix}.world=office: expected one of {list(OFFICE_TASKS)} "
                "(the task also picks the start cell)."
            )
        if self.world == OFFICE and self.automaton != "spot":
            raise ConfigError(
                f"{prefix}.automaton={self.automaton} with {prefix}.world=office: the authors' automata are the "
                f"grid tasks'; use {prefix}.automaton=spot."
            )


@dataclass
class DualLSTMConfig:
    """The paper's network: LSTM over the window ++ LSTM over the history -> MLP -> Q."""

    observation_hidden: int = knob(default_of(DualLSTMQNet, "observation_hidden"), low=1)
    history_hidden: int = knob(default_of(DualLSTMQNet, "history_hidden"), low=1)
    history_encoding: HistoryEncoding = HistoryEncoding(default_of(DualLSTMQNet, "history_encoding"))
    mlp_cells: list[int] = knob(factory=_list_default(DualLSTMQNet, "mlp_cells"), low=1)


@dataclass
class RecurrentConfig:
    """The dual LSTM's reading of each step -> a memory LSTM carried across steps -> MLP -> Q (RecurrentQNet)."""

    step_features: int = knob(default_of(RecurrentQNet, "step_features"), low=1)  # each step's reading
    memory_hidden: int = knob(default_of(RecurrentQNet, "memory_hidden"), low=1)  # width of the memory LSTM
    memory_layers: int = knob(default_of(RecurrentQNet, "memory_layers"), low=1)
    mlp_cells: list[int] = knob(factory=_list_default(RecurrentQNet, "mlp_cells"), low=1)
    observation_hidden: int = knob(default_of(RecurrentQNet, "observation_hidden"), low=1)
    history_hidden: int = knob(default_of(RecurrentQNet, "history_hidden"), low=1)
    history_encoding: HistoryEncoding = HistoryEncoding(default_of(RecurrentQNet, "history_encoding"))


@dataclass
class BeliefQMDPConfig:
    """QMDP on a learned belief (BeliefQMDPNet): a dual-LSTM belief over the world's states, trained on the privileged
    state of replayed steps, averages a fully observable Q-network of (state, automaton state), trained by DQN on it."""

    observation_hidden: int = knob(default_of(DualLSTMQNet, "observation_hidden"), low=1)
    history_hidden: int = knob(default_of(DualLSTMQNet, "history_hidden"), low=1)
    history_encoding: HistoryEncoding = HistoryEncoding(default_of(DualLSTMQNet, "history_encoding"))
    # hidden widths of the belief's MLP on the two LSTMs' states; []: linear
    belief_cells: list[int] = knob(factory=_list_default(make_belief_qmdp_net, "belief_cells"), low=1)
    # the fully observable Q-network: an embedding of each (state, automaton state) pair, then this MLP
    embedding_dim: int = knob(default_of(StateQNet, "embedding_dim"), low=1)
    state_cells: list[int] = knob(factory=_list_default(StateQNet, "mlp_cells"), low=1)


@dataclass
class LSTMConfig:
    """Go-to-goal baseline: LSTM over the window -> MLP -> Q."""

    hidden_size: int = knob(default_of(LSTMQNet, "hidden_size"), low=1)
    mlp_cells: list[int] = knob(factory=_list_default(LSTMQNet, "mlp_cells"), low=1)


@dataclass
class CNNConfig:
    """Go-to-goal baseline: convolutions over the window -> MLP -> Q."""

    channels: list[int] = knob(factory=_list_default(CNNQNet, "channels"), low=1)
    kernel_sizes: list[int] = knob(factory=_list_default(CNNQNet, "kernel_sizes"), low=1)
    mlp_cells: list[int] = knob(factory=_list_default(CNNQNet, "mlp_cells"), low=1)


@dataclass
class MLPConfig:
    """Go-to-goal baseline ("DNN"): the flattened window -> MLP -> Q."""

    mlp_cells: list[int] = knob(factory=_list_default(MLPQNet, "mlp_cells"), low=1)


@dataclass
class NetworkConfig:
    """The Q-network (``network.*``): its kind, and the sizes of each kind in the section of that name."""

    # dual_lstm (reads a history) | recurrent (dual_lstm's reading of each step, then a memory carried across
    # steps; learns from sequences, buffer.sequence_length) | belief_qmdp (QMDP on a belief learned from the
    # privileged world state of replayed steps; acts on the window, history and q) | lstm | cnn | mlp (the window only)
    kind: QNetKind = QNetKind.dual_lstm
    dual_lstm: DualLSTMConfig = field(default_factory=DualLSTMConfig)
    recurrent: RecurrentConfig = field(default_factory=RecurrentConfig)
    belief_qmdp: BeliefQMDPConfig = field(default_factory=BeliefQMDPConfig)
    lstm: LSTMConfig = field(default_factory=LSTMConfig)
    cnn: CNNConfig = field(default_factory=CNNConfig)
    mlp: MLPConfig = field(default_factory=MLPConfig)

    def sizes(self) -> dict[str, Any]:
        """The keyword arguments of the chosen network."""
        section = getattr(self, self.kind.value)
        return {name: getattr(section, name) for name in section.__dataclass_fields__}

    def memory(self) -> tuple[int, int] | None:
        """``(memory_layers, memory_hidden)`` of a recurrent network (the env's primer), else None."""
        if self.kind != "recurrent":
            return None
        return self.recurrent.memory_layers, self.recurrent.memory_hidden


@dataclass
class CollectorConfig:
    """How much to collect, in what batches, by whom (``collector.*``).

    The ``env.num_envs`` envs and ``frames_per_batch`` frames of a batch are the same for every kind: the
    multi-process and Ray kinds split them evenly over ``workers`` processes (each with its own seed derived
    from the run's), so the learner sees batches of the same size and one ``optim.updates_per_batch`` per
    ``frames_per_batch`` frames whatever collects them. Only ``sync`` resumes bit-exactly (its in-flight
    episodes are in the checkpoint); the other kinds resume the weights, replay buffer, optimiser and counters
    and start new episodes in their workers.
    """

    # env steps to train for (ε-steps count); null: the paper's episodes x max_steps
    total_frames: Optional[int] = knob(3_000_000, low=1)
    frames_per_batch: int = knob(512, low=1)  # frames per collector batch = num_envs x steps per env
    # sync: the envs step in the training process | multi_sync: worker processes, each batch waits for all of
    # them | multi_async: worker processes, each batch is the first worker's to finish (its policy may be one
    # batch old) | ray: Ray actors, local or on a cluster (pip install -e ".[ray]"), synchronous batches
    kind: CollectorKind = CollectorKind.sync
    workers: int = knob(1, low=1)  # processes (or Ray actors) that step the envs; sync: 1
    # ray only: address of a running Ray cluster (auto, or the head's host:6379); null: start Ray on this machine
    # with one CPU per worker
    ray_address: Optional[str] = None

    def check(self, prefix: str) -> None:
        if self.kind == "sync" and self.workers != 1:
            raise ConfigError(
                f"{prefix}.workers={self.workers} with {prefix}.kind=sync: sync steps the envs in the training "
                f"process; choose {prefix}.kind=multi_sync, multi_async or ray for several workers."
            )
        if self.ray_address is not None and self.kind != "ray":
            raise ConfigError(
                f"{prefix}.ray_address={self.ray_address!r} with {prefix}.kind={self.kind}: the address is that of a "
                f"Ray cluster; set {prefix}.kind=ray or {prefix}.ray_address=null."
            )
        if self.kind == "ray" and importlib.util.find_spec("ray") is None:
            raise ConfigError(
                f'{prefix}.kind=ray but Ray is not installed; install the extra (pip install -e ".[ray]") or '
                f"choose {prefix}.kind=multi_sync."
            )


@dataclass
class ExplorationConfig:
    """ε-greedy exploration (``exploration.*``); schedules are fractions of the run unless given in frames."""

    # linear: eps_init -> eps_end over the annealing frames | exponential: the paper's eps_init * exp(-rate e / E)
    schedule: Schedule = Schedule(default_of(EpsilonSchedule, "kind"))
    eps_init: float = knob(default_of(EpsilonSchedule, "eps_init"), low=0, high=1)  # ε at the start (paper 1)
    eps_end: float = knob(default_of(EpsilonSchedule, "eps_end"), low=0, high=1)  # final ε or floor (paper 0.001)
    # linear: anneal over this fraction of collector.total_frames ...
    annealing_fraction: float = knob(0.2, low=0, high=1, open_low=True)
    # ... unless a number of frames is given here (a run shorter than that warns)
    annealing_frames: Optional[int] = knob(None, low=1)
    decay_rate: float = knob(default_of(EpsilonSchedule, "decay_rate"), low=0, open_low=True)  # exponential (12)

    def check(self, prefix: str) -> None:
        if self.eps_end > self.eps_init:
            raise ConfigError(
                f"{prefix}.eps_end={self.eps_end} exceeds {prefix}.eps_init={self.eps_init}; ε only decreases."
            )


@dataclass
class ReplayConfig:
    """The replay buffer (``buffer.*``)."""

    size: int = knob(500_000, low=1)  # capacity in frames (paper 1e6)
    batch_size: int = knob(256, low=1)  # frames per gradient step (paper 32)
    learning_starts: int = knob(10_000, low=0)  # frames collected before the first update (paper 32)
    # network.kind=recurrent only: the buffer holds each env's steps in sequences of this many (the batch then has
    # batch_size / sequence_length of them); null: the steps of one collector batch (frames_per_batch / num_envs)
    sequence_length: Optional[int] = knob(None, low=1)

    def check(self, prefix: str) -> None:
        if self.batch_size > self.size:
            raise ConfigError(f"{prefix}.batch_size={self.batch_size} exceeds {prefix}.size={self.size}.")


@dataclass
class LossConfig:
    """The DQN loss and its target network (``loss.*``)."""

    # the learner's discount (its targets, n-step sums, shaping and sink penalty); null: the task's (env.gamma).
    # Below the task's, a move that wastes a step (into a wall) costs more of a state's value than the
    # Q-network's errors; the oracle, the evaluations and every reported ratio keep the task's discount
    gamma: Optional[float] = knob(None, low=0, high=1, open_low=True, open_high=True)
    double_dqn: bool = True  # double DQN targets (paper: plain DQN); max over allowed actions either way
    loss_function: LossFunction = LossFunction.l2  # l2 (paper: MSE) | smooth_l1 | l1
    n_steps: int = knob(1, low=1)  # n-step returns (TorchRL's MultiStepTransform on the buffer); 1: one-step TD
    target_update: TargetUpdate = TargetUpdate.hard  # hard: copy every hard_update_interval | soft: Polyak
    hard_update_interval: int = knob(250, low=1)  # updates between target copies
    tau: float = knob(0.005, low=0, high=1, open_low=True)  # soft only: target <- (1 - tau) target + tau online
    # potential-based shaping (AutomatonShaping): the learner's targets get γΦ(z') - Φ(z), Φ = shaping × (how few
    # automaton steps are left to the next reward), so each step of progress through the task pays about this much
    # and entering the rejecting sink costs Φ; the optimal policies stay the task's, and the env, the evaluations and
    # every reported return keep the task's reward. 0: none (the paper)
    shaping: float = knob(0.0, low=0)
    # subtracted from the learner's reward on entering the rejecting sink (SinkPenalty, after the n-step sums): the
    # loss of every later reward made explicit, so that early greedy policies stop walking into S; not
    # potential-based (more caution near the sink); the env, the evaluations and every reported return keep the
    # task's reward. 0: none (the paper)
    sink_penalty: float = knob(0.0, low=0)
    # advantage learning (Baird; Bellemare et al. 2016, "Increasing the action gap"): each target loses
    # α × (V(s) - Q(s, a)) of the target network at the sample's first state, so every worse action's value falls
    # 1 / (1 - α) times further below the best one's and the optimal policies stay the same; with γ = 0.99 a move
    # that wastes a step (into a wall) is worth only 1 % less than the best, within the networks' errors. 0: DQN
    action_gap: float = knob(0.0, low=0, high=1, open_high=True)
    # network.kind=recurrent only: the first steps of each sampled sequence only warm up the memory (no loss on
    # them), as R2D2's burn-in; 0: every step is learned from
    burn_in: int = knob(0, low=0)
    # network.kind=recurrent only: TD(λ) targets along each replayed sequence (Peng's Q(λ), TorchRL's
    # TDLambdaEstimator), the sequences' counterpart of n-step returns: a reward reaches the steps before it in one
    # update, weighted λ per step (about 1 / (1 - λ) steps: 0.8 is like 5-step returns); null: one-step targets
    lmbda: Optional[float] = knob(None, low=0, high=1, open_low=True)
    # network.kind=dual_lstm only: weight of an auxiliary cross-entropy of the true world state predicted from the
    # features the Q head reads (StatePrediction; privileged, from the replay samples only: the policy still acts on
    # what it observes), so that rare percepts that tell aliased cells apart stay in them; 0: none (the paper)
    state_prediction: float = knob(0.0, low=0)

    def discount(self, task_gamma: float) -> float:
        """The learner's discount: ``gamma``, or the task's ``task_gamma`` where it is null.

        Examples:
            >>> LossConfig().discount(0.99), LossConfig(gamma=0.97).discount(0.99)
            (0.99, 0.97)
        """
        return task_gamma if self.gamma is None else self.gamma


@dataclass
class OptimConfig:
    """Adam and the update rate (``optim.*``)."""

    lr: float = knob(1.0e-3, low=0, open_low=True)  # Adam learning rate (paper 1e-3)
    max_grad_norm: Optional[float] = knob(10.0, low=0, open_low=True)  # gradient-norm clipping; null: none
    updates_per_batch: int = knob(8, low=1)  # gradient steps per collector batch
    # the learning rate at the run's last frame, reached linearly from optim.lr over the last lr_decay_fraction of
    # collector.total_frames (a function of the frames, like ε, so a resumed run continues it); null: constant
    lr_end: Optional[float] = knob(None, low=0)
    lr_decay_fraction: float = knob(0.5, low=0, high=1, open_low=True)  # the part of the run that lr_end decays over

    def check(self, prefix: str) -> None:
        if self.lr_end is not None and self.lr_end > self.lr:
            raise ConfigError(
                f"{prefix}.lr_end={self.lr_end} exceeds {prefix}.lr={self.lr}; the schedule only decreases the "
                f"learning rate: set {prefix}.lr_end <= {self.lr}, or null for a constant one."
            )

    def learning_rate(self, frames: int, total_frames: int) -> float:
        """The learning rate after ``frames`` of ``total_frames`` collected frames.

        Examples:
            >>> OptimConfig(lr=1e-3, lr_end=1e-4, lr_decay_fraction=0.5).learning_rate(75, 100)
            0.00055
        """
        if self.lr_end is None:
            return self.lr
        start = total_frames * (1.0 - self.lr_decay_fraction)
        progress = min(max((frames - start) / (total_frames - start), 0.0), 1.0)
        return (1.0 - progress) * self.lr + progress * self.lr_end


@dataclass
class EvalConfig:
    """Greedy evaluations on fixed seeds (``eval.*``)."""

    interval_frames: int = knob(150_000, low=1)  # frames between evaluations
    episodes: int = knob(32, low=1)  # episodes per evaluation (the same ones each time: eval.seed)
    # world moves per evaluation episode (may differ from the training episodes' env.max_steps); null: the world's
    # paper episode length, the one the oracle's optimum and the paper's numbers are for
    steps: Optional[int] = knob(None, low=1)
    num_envs: int = knob(32, low=1)  # evaluation envs stepped together
    seed: int = knob(12345, low=0, high=_SEED_MAX)  # seed of every evaluation (env and ε-jump draws)
    final_episodes: int = knob(256, low=0)  # episodes of the final evaluation (the results number); 0: none
    # seed of the final evaluation: held-out episodes, not the ones that chose the best policy
    final_seed: int = knob(54321, low=0, high=_SEED_MAX)
    # the policy the final evaluation scores and model.pt holds: best (the best evaluated, from best_policy/) | last
    final_policy: FinalPolicy = FinalPolicy.best
    stop_ratio: Optional[float] = knob(None, low=0, open_low=True)  # stop at the first evaluation scoring this
    oracle: bool = True  # value iteration for the ratio to the fully observable optimum
    # ratio_to_yardstick: the return of the QMDP policy over the exact belief (what an agent seeing observations,
    # its moves and q reaches; the warehouse: the team's, over both agents' pooled percepts) on the final evaluation's
    # episodes; null: where the exact belief is tractable (small products, ε-jumps chosen by the agent; the
    # warehouse) | true: always (an error where it is not) | false: never
    yardstick: Optional[bool] = None

    def check(self, prefix: str) -> None:
        if self.yardstick and not self.oracle:
            raise ConfigError(
                f"{prefix}.yardstick=true with {prefix}.oracle=false: the yardstick's QMDP policy acts on the "
                f"oracle's Q-values; set {prefix}.oracle=true or {prefix}.yardstick=false."
            )
        if self.final_episodes and self.final_seed == self.seed:
            raise ConfigError(
                f"{prefix}.final_seed={self.final_seed} equals {prefix}.seed: the final evaluation would score the "
                f"policy on the episodes that chose it; give it other episodes (e.g. {prefix}.final_seed="
                f"{(self.seed + 1) % (_SEED_MAX + 1)})."
            )


@dataclass
class LoggerConfig:
    """Where scalars and figures go (``logger.*``)."""

    # wandb (offline into run_dir/logs/wandb without an API key) | csv (run_dir/logs/<run>/scalars) | none
    backend: LoggerBackend = LoggerBackend.wandb
    project: str = "torchrl_ltl"  # W&B project
    mode: WandbMode = WandbMode.auto  # W&B: auto (offline without credentials) | offline | online
    interval_frames: int = knob(20_480, low=1)  # frames between training-scalar logs
    progress: bool = True  # tqdm progress bar (frames, recent episode reward, ε, last evaluation score)


@dataclass
class CheckpointConfig:
    """Checkpoints (``checkpoint.*``), on ``torchrl.checkpoint``; SIGINT/SIGTERM always saves before exit."""

    # frames between checkpoints; one is always written at the end (and on a signal); null: only that one
    interval_frames: Optional[int] = knob(1_000_000, low=1)
    replay_buffer: bool = True  # include the filled part of the replay buffer (resume then continues exactly)
    keep_last: int = knob(2, low=1)  # checkpoints kept (a damaged newest one falls back on the one before)


@dataclass
class OutputsConfig:
    """Figures of the run folder (``outputs.*``)."""

    figures: bool = True  # reward_curve.png (paper style) and the greedy path figure
    path_steps: Optional[int] = knob(None, low=1)  # env steps of the path figure; null: the episode length


# ------------------------------------------------------------------------------------------------ recipes
@dataclass
class ExperimentConfig:
    """What every training recipe shares: run identity, collection, exploration, replay, loss, optimiser,
    evaluation, logging, checkpoints."""

    name: str = "dqn"  # run name: folder runs/<name>/seed<seed>, logger run name
    seed: int = knob(0, low=0, high=_SEED_MAX)  # seeds python, numpy, torch and the training env
    threads: int = knob(1, low=1)  # torch intra-op threads (small networks: one is fastest, see torch_threads)
    device: str = "cpu"  # where envs, networks and the replay buffer live
    run_dir: str = "runs/${name}/seed${seed}"  # outputs: checkpoint/, best_policy/, metrics.json, model.pt...
    # true: continue the run in run_dir from its newest checkpoint; false refuses to overwrite one
    resume: bool = False
    # with resume=true, also take changed learning settings (optim, loss, exploration, replay batch...), recorded
    # in metrics.json; without, only the run's length, evaluation, logging, checkpoint and output settings change
    resume_changes: bool = False
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    buffer: ReplayConfig = field(default_factory=ReplayConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)

    #: Keys a resumed run must keep (dotted prefixes): they shape the saved state or what was logged means.
    frozen_on_resume: ClassVar[tuple[str, ...]] = ()
    #: Keys a resumed run may change freely: how long it runs, how it is evaluated, logged, saved and drawn.
    free_on_resume: ClassVar[tuple[str, ...]] = (
        "resume", "resume_changes", "threads", "collector.total_frames", "collector.ray_address", "eval",
        "logger.interval_frames", "logger.progress", "logger.mode", "checkpoint", "outputs", "paper_result",
    )  # fmt: skip

    def sequence_length(self) -> int | None:
        """Steps per replayed sequence (a network with a memory across steps), or None: flat transitions."""
        return None

    def check(self, prefix: str) -> None:
        num_envs = self.env.num_envs  # every recipe's env section has num_envs
        if self.collector.frames_per_batch % num_envs:
            raise ConfigError(
                f"collector.frames_per_batch={self.collector.frames_per_batch} is not a multiple of "
                f"env.num_envs={num_envs}; every env makes the same number of steps per batch."
            )
        workers = self.collector.workers
        if num_envs % workers:
            raise ConfigError(
                f"env.num_envs={num_envs} is not a multiple of collector.workers={workers}; each worker steps the "
                "same number of envs."
            )
        if self.collector.kind == "multi_async" and self.loss.n_steps > 1:
            raise ConfigError(
                f"loss.n_steps={self.loss.n_steps} with collector.kind=multi_async: n-step returns need each env's "
                "steps in order, and asynchronous batches interleave the workers' envs; use collector.kind=multi_sync "
                "or ray (synchronous batches), or loss.n_steps=1."
            )


_FROZEN = ("name", "seed", "device", "env", "network", "buffer.size", "buffer.sequence_length",
           "collector.frames_per_batch", "loss.n_steps",
           "loss.gamma", "logger.backend", "logger.project")  # fmt: skip


@dataclass
class DQNConfig(ExperimentConfig):
    """``recipes/dqn.py``: DQN on the paper's grid worlds and office."""

    paper_result: Optional[float] = None  # the paper's reported number for this experiment (drawn on the curve)
    env: EnvConfig = field(default_factory=EnvConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    outputs: OutputsConfig = field(default_factory=OutputsConfig)
    frozen_on_resume: ClassVar[tuple[str, ...]] = _FROZEN

    def check(self, prefix: str) -> None:
        super().check(prefix)
        if (self.network.kind in HISTORY_READERS) != (self.env.history is not None):
            raise ConfigError(
                f"env.history={self.env.history} with network.kind={self.network.kind}: the dual LSTM and the "
                "recurrent network read a history (env.history=q or label), the baselines read the observation "
                "window only (env.history=null)."
            )
        self._check_sequences()
        if self.loss.state_prediction and self.network.kind != "dual_lstm":
            raise ConfigError(
                f"loss.state_prediction={self.loss.state_prediction} with network.kind={self.network.kind}: the state "
                "is predicted from the dual LSTM's features; use network.kind=dual_lstm or loss.state_prediction=0."
            )

    def privileged_keys(self) -> list[str | tuple[str, str]]:
        """The true world state's keys that the replay buffer must also hold, for the learner only.

        ``loss.state_prediction`` reads each sample's state, ``network.kind=belief_qmdp`` also the next one's (its
        fully observable Q-network's targets).

        Examples:
            >>> DQNConfig().privileged_keys(), DQNConfig(loss=LossConfig(state_prediction=1.0)).privileged_keys()
            ([], ['state'])
        """
        state = PRIVILEGED_KEYS["state"]
        if self.network.kind == "belief_qmdp":
            return [state, ("next", state)]
        return [state] if self.loss.state_prediction else []

    def sequence_length(self) -> int | None:
        """Steps per replayed sequence of a recurrent network (``buffer.sequence_length`` or one batch's), else None."""
        if self.network.kind != "recurrent":
            return None
        return self.buffer.sequence_length or self.collector.frames_per_batch // self.env.num_envs

    def _check_sequences(self) -> None:
        if self.network.kind != "recurrent":
            for key, value, idle in (("buffer.sequence_length", self.buffer.sequence_length, None),
                                     ("loss.burn_in", self.loss.burn_in, 0),
                                     ("loss.lmbda", self.loss.lmbda, None)):  # fmt: skip
                if value != idle:
                    raise ConfigError(
                        f"{key}={value} with network.kind={self.network.kind}: only the recurrent network learns "
                        f"from sequences; set network.kind=recurrent or drop {key}."
                    )
            return
        length, steps = self.sequence_length(), self.collector.frames_per_batch // self.env.num_envs
        problems = [
            (self.loss.n_steps > 1, f"loss.n_steps={self.loss.n_steps}: n-step returns are summed over the flat "
             "transitions, not within sequences; use loss.n_steps=1 (and loss.lmbda for multi-step targets along "
             "the sequences)"),
            (steps % length, f"buffer.sequence_length={length} does not divide the {steps} steps each env makes per "
             "collector batch (collector.frames_per_batch / env.num_envs)"),
            (self.buffer.batch_size % length, f"buffer.batch_size={self.buffer.batch_size} is not a multiple of "
             f"the sequence length {length}"),
            (self.loss.burn_in >= length, f"loss.burn_in={self.loss.burn_in} leaves no step of the "
             f"{length}-step sequences to learn from"),
        ]  # fmt: skip
        for failed, message in problems:
            if failed:
                raise ConfigError(f"network.kind=recurrent: {message}.")


@dataclass
class WarehouseEnvConfig:
    """The two-agent warehouse (``env.*`` of ``recipes/marl_warehouse.py``)."""

    # null: the paper's two-state GF(a & F b) automaton (q0 -a-> q1 -b-> q0); or an LTL formula over a, b
    task: Optional[str] = None
    reward: float = knob(DEFAULT_REWARD, low=0, open_low=True)  # reward of a rewarded automaton transition
    reward_mode: RewardMode = RewardMode(DEFAULT_REWARD_MODE)  # every mode pays alike on the paper's automaton
    history_size: int = knob(DEFAULT_HISTORY_SIZE, low=1)  # k: each agent's q history and the message
    obs_window: int = knob(DEFAULT_OBS_WINDOW, low=1)  # j + 1: observations in each agent's window
    max_steps: int = knob(WAREHOUSE_MAX_STEPS, low=1)  # joint steps per episode (paper 300)
    # the task's discount: the joint oracle's, the team yardstick's and every ratio's (the learner's: loss.gamma)
    gamma: float = knob(DEFAULT_GAMMA, low=0, high=1, open_low=True, open_high=True)
    move_success: float = knob(default_of(Warehouse, "move_success"), low=0, high=1)  # intended move's probability
    observe_correct: float = knob(default_of(Warehouse, "observe_correct"), low=0, high=1)  # observing the cell
    num_envs: int = knob(64, low=1)  # warehouses stepped together (paper 1)

    def check(self, prefix: str) -> None:
        if self.task is not None and not self.task:
            raise ConfigError(f"{prefix}.task='': expected null (the paper's automaton) or an LTL formula over a, b.")


@dataclass
class WarehouseNetworkConfig:
    """Each agent's Q-network (parameters not shared between the agents)."""

    message: bool = True  # true: also read the partner's q history (paper) | false: no-communication ablation
    observation_hidden: int = knob(default_of(DualLSTMQNet, "observation_hidden"), low=1)
    history_hidden: int = knob(default_of(DualLSTMQNet, "history_hidden"), low=1)
    # message only: width of the partner-history LSTM; null: history_hidden
    partner_hidden: Optional[int] = knob(default_of(MessageDualLSTMQNet, "partner_hidden"), low=1)
    history_encoding: HistoryEncoding = HistoryEncoding(default_of(DualLSTMQNet, "history_encoding"))
    mlp_cells: list[int] = knob(factory=_list_default(DualLSTMQNet, "mlp_cells"), low=1)

    def sizes(self) -> dict[str, Any]:
        """The keyword arguments of each agent's network."""
        names = ["observation_hidden", "history_hidden", "history_encoding", "mlp_cells"]
        names += ["partner_hidden"] if self.message else []
        return {name: getattr(self, name) for name in names}


@dataclass
class WarehouseOutputsConfig(OutputsConfig):
    """Figures of the warehouse run folder."""

    path_steps: Optional[int] = knob(120, low=1)  # env steps of the recorded greedy episode for paths.png
    path_rounds: int = knob(3, low=1)  # panels of paths.png: the first team rounds (the paper shows three)


@dataclass
class WarehouseConfig(ExperimentConfig):
    """``recipes/marl_warehouse.py``: decentralised DQN of the two warehouse agents."""

    name: str = "marl_warehouse"
    loss: LossConfig = field(default_factory=LossConfig)
    env: WarehouseEnvConfig = field(default_factory=WarehouseEnvConfig)
    network: WarehouseNetworkConfig = field(default_factory=WarehouseNetworkConfig)
    outputs: WarehouseOutputsConfig = field(default_factory=WarehouseOutputsConfig)
    frozen_on_resume: ClassVar[tuple[str, ...]] = _FROZEN

    def check(self, prefix: str) -> None:
        super().check(prefix)
        if self.eval.steps is not None:
            raise ConfigError(
                f"eval.steps={self.eval.steps}: the warehouse evaluates episodes of env.max_steps={self.env.max_steps} "
                "moves (the joint oracle's length); set env.max_steps instead."
            )
        for key in ("shaping", "sink_penalty"):
            if getattr(self.loss, key):
                raise ConfigError(
                    f"loss.{key}={getattr(self.loss, key)}: the warehouse recipe does not change its agents' "
                    f"rewards; set loss.{key}=0."
                )
        if self.loss.state_prediction:
            raise ConfigError(
                f"loss.state_prediction={self.loss.state_prediction}: the warehouse agents' networks have no state "
                "head; set loss.state_prediction=0."
            )
        for key, idle in (("burn_in", 0), ("lmbda", None)):
            if getattr(self.loss, key) != idle:
                raise ConfigError(
                    f"loss.{key}={getattr(self.loss, key)}: the warehouse agents have no recurrent memory and "
                    f"learn from single transitions; drop loss.{key}."
                )
        if self.outputs.path_steps is not None and self.outputs.path_steps > self.env.max_steps:
            raise ConfigError(
                f"outputs.path_steps={self.outputs.path_steps} exceeds env.max_steps={self.env.max_steps}, where "
                "episodes end."
            )


@dataclass
class AnimationConfig:
    actions: int = knob(12, low=0)  # the GIF shows the first this many actions; 0: no GIF
    record_every: int = knob(120, low=1)  # simulation steps between two GIF frames (240 Hz; a move takes ~600)
    fps: float = knob(10.0, low=0, open_low=True)  # GIF frames per second


@dataclass
class BulletLoggerConfig:
    backend: LoggerBackend = LoggerBackend.wandb  # wandb (offline without credentials) | csv | none
    project: str = "torchrl_ltl"  # W&B project
    mode: WandbMode = WandbMode.auto  # W&B: auto | offline | online


@dataclass
class BulletOfficeConfig:
    """``recipes/bullet_office.py``: an office policy driving the PyBullet TurtleBot."""

    name: str = "bullet_office"  # logger run name
    # model: <run_dir>/model.pt | best: <run_dir>/best_policy (the best evaluated) | checkpoint: the newest
    # checkpoint (of a run still training) | oracle: the fully observable optimum (reads the privileged state)
    policy: PolicySource = PolicySource.model
    run_dir: Optional[str] = None  # a recipes/dqn.py run folder of an office experiment (world, task, transforms)
    experiment: Optional[str] = None  # policy=oracle only: an office experiment of recipes/config (no run_dir)
    seed: int = knob(12345, low=0, high=_SEED_MAX)  # seeds the motion noise and observation draws
    threads: int = knob(1, low=1)  # torch intra-op threads (the network is tiny)
    steps: int = knob(300, low=1)  # env steps to run (ε-jumps included); a violation restarts at the start cell
    success: float = knob(0.9, low=0, high=1, open_low=True)  # probability the robot drives the commanded way
    output_dir: Optional[str] = None  # null: <run_dir>/bullet_<policy>, or runs/bullet_office/<experiment>/oracle
    image_size: int = knob(320, low=64)  # overhead camera image side in pixels (also the GIF's)
    animation: AnimationConfig = field(default_factory=AnimationConfig)
    logger: BulletLoggerConfig = field(default_factory=BulletLoggerConfig)
    progress: bool = True  # tqdm bar over the steps

    def check(self, prefix: str) -> None:
        if self.policy != "oracle" and (self.run_dir is None or self.experiment is not None):
            raise ConfigError(
                f"policy={self.policy} with run_dir={self.run_dir!r}, experiment={self.experiment!r}: a trained "
                "policy comes from a run folder of recipes/dqn.py; set run_dir=<that folder> and experiment=null."
            )
        if self.policy == "oracle" and (self.run_dir is None) == (self.experiment is None):
            raise ConfigError(
                f"policy=oracle with run_dir={self.run_dir!r}, experiment={self.experiment!r}: give exactly one of "
                "them, the office run (a run folder) or experiment (e.g. office_task1_4dir) whose task it solves."
            )


#: ConfigStore names of the recipes' schemas (``defaults: [<name>, _self_]`` in an experiment YAML).
SCHEMAS = {
    "dqn_schema": DQNConfig,
    "marl_warehouse_schema": WarehouseConfig,
    "bullet_office_schema": BulletOfficeConfig,
}


def register_configs() -> None:
    """Register the recipes' schemas in Hydra's ConfigStore (idempotent)."""
    store = ConfigStore.instance()
    for name, node in SCHEMAS.items():
        store.store(name=name, node=node)
