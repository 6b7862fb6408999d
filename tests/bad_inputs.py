"""The bad-input suite: at every public entry point, each bad input and the project exception it must raise.

``tests/test_bad_inputs.py`` checks every case; ``python tests/bad_inputs.py`` runs them all and prints how many
bad inputs the suite covers and how many raised the expected project exception (naming the value and the fix).
"""

from __future__ import annotations

import math
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import (
    GridWorld,
    HoldWrapper,
    PLPOMDPEnv,
    WarehouseEnv,
    make_product_env,
    make_warehouse_env,
    paper_gridworld,
)
from torchrl_ltl.errors import (
    ConfigError,
    LTLSyntaxError,
    MalformedMapError,
    NoParentEnvError,
    ProbabilityError,
    ShapeError,
    TooManyPropositionsError,
    TorchRLLTLError,
    TranslationBudgetError,
    UnknownPropositionError,
)
from torchrl_ltl.evaluation import JointOracle, Oracle, TeamBelief, TeamBeliefPolicy, evaluate, evaluate_agents
from torchrl_ltl.training import DQNConfig, RunCheckpoint, WarehouseConfig, load_config, task_world, task_yardstick
from torchrl_ltl.transforms import AutomatonHistory, Labeller, LDGBAProduct, ObservationWindow, PreviousAction

TASK2 = "GF(a & F b) & G !c"


def _model():
    return paper_gridworld("task")


def _step(action: torch.Tensor) -> None:
    env = PLPOMDPEnv(_model(), num_envs=2, seed=0)
    env.step(env.reset().set("action", action))


def _step_warehouse(action: torch.Tensor) -> None:
    env = WarehouseEnv(2, seed=0)
    td = env.reset()
    td["agents", "action"] = action
    env.step(td)


def _oracle() -> Oracle:
    return Oracle(_model(), TASK2)


def _evaluate(policy, oracle, yardstick=None) -> None:
    env = make_product_env(_model(), TASK2, num_envs=2, seed=0)
    evaluate(env, policy, episodes=2, steps=3, oracle=oracle, yardstick=yardstick)


def _damaged_checkpoint(how: str, component: str) -> None:
    """A run folder whose only checkpoint has one file damaged; resuming it must say so, not load it."""
    run_dir = Path(tempfile.mkdtemp())
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(16))
    buffer.extend(TensorDict({"x": torch.ones(4)}, [4]))
    RunCheckpoint(run_dir, components={"net": torch.nn.Linear(2, 2), "progress": {"frames": 4}},
                  replay_buffer=buffer).save(4)  # fmt: skip
    file = next(f for f in (run_dir / "checkpoint").rglob("*") if f.is_file() and component in str(f))
    if how == "truncate":
        file.write_bytes(file.read_bytes()[: max(1, file.stat().st_size // 2)])
    elif how == "zero":
        file.write_bytes(bytes(file.stat().st_size))
    else:
        file.unlink()
    RunCheckpoint.newest_usable(run_dir)


#: (case, the call with the bad input, the project exception, a regular expression its message must match)
def _left(observation: torch.Tensor) -> torch.Tensor:
    return torch.stack([observation[..., 0] < 0, observation[..., 2] > 0], -1)


def _label(fn, in_keys=None) -> None:
    from torchrl.envs import GymEnv, TransformedEnv

    TransformedEnv(GymEnv("CartPole-v1"), Labeller(fn, aps=["a", "b"], in_keys=in_keys)).reset()


def _vectorised():
    from torchrl.envs import GymEnv

    return GymEnv("CartPole-v1", num_envs=3)  # a gymnasium vector env: all rows step at once


def _gf_a() -> LDGBA:
    return LDGBA.from_ltl("FG a | GF b", aps=["a", "b"])


def _labels() -> TensorDict:
    return TensorDict({"label": torch.zeros(2, dtype=torch.long)}, [2])


def _no_hold_product() -> None:
    from torchrl.envs import Compose, GymEnv, TransformedEnv

    env = GymEnv("CartPole-v1", categorical_action_encoding=True)
    TransformedEnv(env, Compose(Labeller(_left, aps=["a", "b"]), LDGBAProduct(_gf_a()))).reset()


def _visited_offline() -> None:
    td = TensorDict({"q": torch.zeros(2, dtype=torch.long), "visited": torch.zeros(2, dtype=torch.long)}, [2])
    AutomatonHistory(3, visited_key="visited")(td)


CASES: list[tuple[str, Callable[[], object], type[TorchRLLTLError], str]] = [
    # --- envs: seeds, devices, actions, maps
    ("PLPOMDPEnv seed=-1", lambda: PLPOMDPEnv(_model(), seed=-1), ConfigError, r"seed=-1 must be an integer"),
    ("PLPOMDPEnv seed=1.5", lambda: PLPOMDPEnv(_model(), seed=1.5), ConfigError, r"seed=1\.5 must be an integer"),
    ("PLPOMDPEnv seed=2**64", lambda: PLPOMDPEnv(_model(), seed=2**64), ConfigError, r"seed=18446744073709551616"),
    ("PLPOMDPEnv seed=True", lambda: PLPOMDPEnv(_model(), seed=True), ConfigError, r"seed=True must be an integer"),
    ("PLPOMDPEnv set_seed(-3)", lambda: PLPOMDPEnv(_model()).set_seed(-3), ConfigError, r"seed=-3"),
    ("PLPOMDPEnv device='gpu'", lambda: PLPOMDPEnv(_model(), device="gpu"), ConfigError, r"device='gpu' is not a"),
    ("PLPOMDPEnv num_envs=0", lambda: PLPOMDPEnv(_model(), num_envs=0), ConfigError, r"num_envs must be a positive"),
    ("PLPOMDPEnv float action", lambda: _step(torch.tensor([0.5, 1.0])), ConfigError, r"dtype torch\.float32"),
    ("PLPOMDPEnv bool action", lambda: _step(torch.tensor([True, False])), ConfigError, r"dtype torch\.bool"),
    ("PLPOMDPEnv action shape", lambda: _step(torch.tensor([[0, 1]]).expand(2, 2)), ConfigError, r"shape \[2, 2\]"),
    ("PLPOMDPEnv action range", lambda: _step(torch.tensor([0, 9])), ConfigError, r"actions \[9\] are out of range"),
    ("WarehouseEnv seed=-1", lambda: WarehouseEnv(2, seed=-1), ConfigError, r"WarehouseEnv: seed=-1"),
    ("WarehouseEnv device='tpu'", lambda: WarehouseEnv(2, device="tpu"), ConfigError, r"device='tpu' is not a"),
    ("WarehouseEnv float action", lambda: _step_warehouse(torch.zeros(2, 2)), ConfigError, r"integer action ids"),
    (
        "GridWorld start=(True, False)",
        lambda: GridWorld(". .", start=(True, False)),
        MalformedMapError,
        r"start=\(True, False\) must be",
    ),
    ("GridWorld start=[]", lambda: GridWorld(". .", start=[]), MalformedMapError, r"start=\[\] must be"),
    ("GridWorld start='z'", lambda: GridWorld(". .", start="z"), MalformedMapError, r"start='z' is neither"),
    (
        "GridWorld 300x300 dense",
        lambda: GridWorld("\n".join([" ".join(["."] * 300)] * 300), tables="dense"),
        MalformedMapError,
        r"a 300x300 map \(90,000 free cells\) needs .* GiB",
    ),
    ("GridWorld move_success=1.5", lambda: GridWorld(". .", move_success=1.5), ConfigError, r"move_success"),
    ("GridWorld unknown character", lambda: GridWorld(". z"), MalformedMapError, r"unknown character 'z'"),
    # --- products and their tasks
    (
        "make_product_env unknown proposition",
        lambda: make_product_env(_model(), "GF d", num_envs=2),
        UnknownPropositionError,
        r"the formula 'GF d' uses \['d'\], which is missing from aps",
    ),
    (
        "make_product_env LDGBA over unknown proposition",
        lambda: make_product_env(_model(), LDGBA.from_ltl("GF d"), num_envs=2),
        UnknownPropositionError,
        r"\['d'\]",
    ),  # fmt: skip
    (
        "make_product_env model='task'",
        lambda: make_product_env("task", TASK2, num_envs=2),
        ConfigError,
        r"model must be a PLPOMDP or a GridWorld, got str",
    ),
    (
        "make_product_env task=42",
        lambda: make_product_env(_model(), 42, num_envs=2),
        ConfigError,
        r"task must be an LTL formula string or an LDGBA, got int",
    ),
    (
        "make_product_env window_of='features'",
        lambda: make_product_env(_model(), TASK2, num_envs=2, window_of="features"),
        ConfigError,
        r"window_of='features' is not one of \['observation', 'observation_index'\]",
    ),
    (
        "make_product_env id window with constant padding",
        lambda: make_product_env(_model(), TASK2, num_envs=2, window_of="observation_index", padding="constant"),
        ConfigError,
        r"padding='constant' with window_of='observation_index'.*pass padding='same'",
    ),
    (
        "make_product_env previous_action with an id window",
        lambda: make_product_env(_model(), TASK2, num_envs=2, window_of="observation_index", previous_action=True),
        ConfigError,
        r"previous_action=True with window_of='observation_index'.*no room for the moves",
    ),
    ("make_warehouse_env task='GF c'", lambda: make_warehouse_env(2, task="GF c"), UnknownPropositionError, r"c"),
    ("LDGBA.from_ltl syntax", lambda: LDGBA.from_ltl("GF (a &"), LTLSyntaxError, r"GF \(a &"),
    ("LDGBA.from_ltl timeout=0", lambda: LDGBA.from_ltl("GF a", timeout=0), ConfigError, r"timeout=0: expected"),
    ("LDGBA.from_ltl max_states=0", lambda: LDGBA.from_ltl("GF a", max_states=0), ConfigError, r"max_states=0"),
    (
        "LDGBA.from_ltl over max_states",
        lambda: LDGBA.from_ltl("FG a | GF b", max_states=1),
        TranslationBudgetError,
        r"needs more than max_states=1",
    ),
    # --- oracles and evaluation
    (
        "Oracle reward=nan",
        lambda: Oracle(_model(), TASK2, reward=math.nan),
        ConfigError,
        r"reward=nan must be a finite",
    ),
    (
        "Oracle reward=inf",
        lambda: Oracle(_model(), TASK2, reward=math.inf),
        ConfigError,
        r"reward=inf must be a finite",
    ),
    ("Oracle gamma=1.0", lambda: Oracle(_model(), TASK2, gamma=1.0), ConfigError, r"gamma=1\.0 must lie strictly"),
    ("Oracle task=42", lambda: Oracle(_model(), 42), ConfigError, r"must be an LDGBA or an LTL formula.*got int"),
    ("Oracle unknown proposition", lambda: Oracle(_model(), "GF d"), UnknownPropositionError, r"\['d'\]"),
    ("Oracle.expected(-5)", lambda: _oracle().expected(-5), ConfigError, r"steps=-5 must be an integer >= 0"),
    ("Oracle.expected(1.5)", lambda: _oracle().expected(1.5), ConfigError, r"steps=1\.5 must be an integer"),
    ("JointOracle reward=nan", lambda: JointOracle(reward=math.nan), ConfigError, r"reward=nan must be a finite"),
    ("TeamBelief oracle='x'", lambda: TeamBelief("x"), ConfigError, r"oracle must be a JointOracle, got str"),
    ("TeamBeliefPolicy oracle=None", lambda: TeamBeliefPolicy(None), ConfigError, r"a JointOracle, got NoneType"),
    ("evaluate policy=None", lambda: _evaluate(None, None), ConfigError, r"policy must be a TensorDict module"),
    (
        "evaluate oracle=0.0",
        lambda: _evaluate(_oracle().policy(), 0.0),
        ConfigError,
        r"oracle's return is 0\.0",
    ),
    ("evaluate oracle=nan", lambda: _evaluate(_oracle().policy(), math.nan), ConfigError, r"oracle's return is nan"),
    (
        "evaluate yardstick=-1.0",
        lambda: _evaluate(_oracle().policy(), None, -1.0),
        ConfigError,
        r"yardstick's return is -1\.0.*yardstick=None",
    ),
    (
        "evaluate_agents policy=None",
        lambda: evaluate_agents(make_warehouse_env(2), None, episodes=2, steps=3),
        ConfigError,
        r"evaluate_agents: policy must be",
    ),
    # --- recipe configs (the command line's overrides, after Hydra's own type and choice checks)
    ("config seed=-1", lambda: load_config({"seed": -1}, DQNConfig), ConfigError, r"seed=-1: expected an integer"),
    ("config seed=2**32", lambda: load_config({"seed": 2**32}, DQNConfig), ConfigError, r"seed=4294967296"),
    ("config eval.seed=-1", lambda: load_config({"eval": {"seed": -1}}, DQNConfig), ConfigError, r"eval\.seed=-1"),
    (
        "config device=gpu",
        lambda: load_config({"device": "gpu"}, DQNConfig) and _start({"device": "gpu"}),
        ConfigError,
        r"device='gpu' is not a torch device",
    ),
    ("config optim.lr=-1", lambda: load_config({"optim": {"lr": -1.0}}, DQNConfig), ConfigError, r"optim\.lr=-1\.0"),
    (
        "config env.reward=nan",
        lambda: load_config({"env": {"reward": math.nan}}, DQNConfig),
        ConfigError,
        r"env\.reward=nan",
    ),
    (
        "config optim.lr_end above optim.lr",
        lambda: load_config({"optim": {"lr": 1e-3, "lr_end": 1e-2}}, DQNConfig),
        ConfigError,
        r"optim\.lr_end=0\.01 exceeds optim\.lr=0\.001",
    ),
    ("config unknown key", lambda: load_config({"optim": {"lrr": 1}}, DQNConfig), ConfigError, r"Key 'lrr' not in"),
    (
        "config collector.workers=2 with sync",
        lambda: load_config({"collector": {"workers": 2}}, DQNConfig),
        ConfigError,
        r"collector\.workers=2 with collector\.kind=sync",
    ),
    (
        "config collector workers not dividing num_envs",
        lambda: load_config({"collector": {"kind": "multi_sync", "workers": 3}}, DQNConfig),
        ConfigError,
        r"env\.num_envs=64 is not a multiple of .*workers=3",
    ),
    (
        "config multi_async with n-step returns",
        lambda: load_config({"collector": {"kind": "multi_async", "workers": 2}, "loss": {"n_steps": 3}}, DQNConfig),
        ConfigError,
        r"loss\.n_steps=3 with .*async",
    ),
    (
        "config unknown choice",
        lambda: load_config({"env": {"world": "moon"}}, DQNConfig),
        ConfigError,
        r"Invalid value 'moon'",
    ),
    (
        "warehouse config env.gamma=1",
        lambda: load_config({"env": {"gamma": 1.0}}, WarehouseConfig),
        ConfigError,
        r"env\.gamma=1\.0: expected a number in \(0, 1\)",
    ),
    (
        "warehouse config loss.shaping=5",
        lambda: load_config({"loss": {"shaping": 5.0}}, WarehouseConfig),
        ConfigError,
        r"loss\.shaping=5\.0: the warehouse recipe does not change its agents' rewards",
    ),
    (
        "warehouse config loss.sink_penalty=5",
        lambda: load_config({"loss": {"sink_penalty": 5.0}}, WarehouseConfig),
        ConfigError,
        r"loss\.sink_penalty=5\.0: the warehouse recipe does not change its agents' rewards",
    ),
    (
        "warehouse config loss.state_prediction=1",
        lambda: load_config({"loss": {"state_prediction": 1.0}}, WarehouseConfig),
        ConfigError,
        r"loss\.state_prediction=1\.0: the warehouse agents' networks have no state head",
    ),
    (
        "warehouse config loss.burn_in=2",
        lambda: load_config({"loss": {"burn_in": 2}}, WarehouseConfig),
        ConfigError,
        r"loss\.burn_in=2: the warehouse agents have no recurrent memory",
    ),
    (
        "warehouse config loss.lmbda=0.8",
        lambda: load_config({"loss": {"lmbda": 0.8}}, WarehouseConfig),
        ConfigError,
        r"loss\.lmbda=0\.8: the warehouse agents have no recurrent memory",
    ),
    (
        "config loss.lmbda=0",
        lambda: load_config({"network": {"kind": "recurrent"}, "loss": {"lmbda": 0.0}}, DQNConfig),
        ConfigError,
        r"loss\.lmbda",
    ),
    (
        "config network.kind=belief_qmdp loss.state_prediction=1",
        lambda: load_config({"network": {"kind": "belief_qmdp"}, "loss": {"state_prediction": 1.0}}, DQNConfig),
        ConfigError,
        r"loss\.state_prediction=1\.0 with network\.kind=belief_qmdp: the state is predicted from the dual LSTM",
    ),
    (
        "config loss.shaping=-1",
        lambda: load_config({"loss": {"shaping": -1.0}}, DQNConfig),
        ConfigError,
        r"loss\.shaping",
    ),
    (
        "warehouse config eval.yardstick=true without the oracle",
        lambda: load_config({"eval": {"yardstick": True, "oracle": False}}, WarehouseConfig),
        ConfigError,
        r"eval\.yardstick=true with eval\.oracle=false",
    ),
    (
        "config eval.yardstick=true without the oracle",
        lambda: load_config({"eval": {"yardstick": True, "oracle": False}}, DQNConfig),
        ConfigError,
        r"eval\.yardstick=true with eval\.oracle=false",
    ),
    (
        "task_yardstick eval.yardstick=true with random ε-jumps",
        lambda: _yardstick(
            {
                "env": {"task": "task1", "automaton": "authors", "epsilon": "random", "epsilon_prob": 0.05},
                "eval": {"yardstick": True},
            }
        ),  # fmt: skip
        ConfigError,
        r"eval\.yardstick=true: epsilon='random'.*set eval\.yardstick=null or false",
    ),
    (
        "resume into an unwritable run_dir",
        lambda: _start({"run_dir": "/proc/torchrl_ltl_run"}),
        ConfigError,
        r"run_dir='/proc/torchrl_ltl_run' cannot be written",
    ),
    # --- bringing one's own env: labels, holds, transforms without an env
    ("Labeller fn=3", lambda: Labeller(3, aps=["a"]), ConfigError, r"fn must be callable"),
    ("Labeller aps='ab'", lambda: Labeller(_left, aps="ab"), ConfigError, r"aps must be a sequence of proposition"),
    ("Labeller aps=[a, a]", lambda: Labeller(_left, aps=["a", "a"]), ConfigError, r"distinct names.*\['a', 'a'\]"),
    ("Labeller 17 aps", lambda: Labeller(_left, aps=[f"p{i}" for i in range(17)]), TooManyPropositionsError, r"17"),
    ("Labeller fn shape", lambda: _label(lambda x: x[..., :1].float()), ShapeError, r"last dim must be 2 .* or 4"),
    ("Labeller probability 1.5", lambda: _label(lambda x: x[..., :2].abs() + 1.5), ProbabilityError, r"\[0, 1\]"),
    ("Labeller batch shape", lambda: _label(lambda x: torch.zeros(5, 2)), ShapeError, r"shape \[5, 2\] for a batch"),
    ("Labeller missing key", lambda: _label(_left, in_keys=["pixels"]), ConfigError, r"no 'pixels'"),
    (
        "PreviousAction in_key=out_key",
        lambda: PreviousAction(4, "obs", "obs"),
        ConfigError,
        r"both 'obs'.*another out_key",
    ),
    ("PreviousAction num_actions=0", lambda: PreviousAction(0), ConfigError, r"num_actions must be an .*got 0"),
    ("HoldWrapper not an env", lambda: HoldWrapper(_model()), ConfigError, r"must be a TorchRL EnvBase, got PLPOMDP"),
    ("HoldWrapper env with hold", lambda: HoldWrapper(PLPOMDPEnv(_model())), ConfigError, r"already takes a 'hold'"),
    ("HoldWrapper vectorised env", lambda: HoldWrapper(_vectorised()), ConfigError, r"batch size \[3\] and steps"),
    ("product on an env without hold", lambda: _no_hold_product(), ConfigError, r"Wrap it: .*HoldWrapper"),
    ("history offline, no num_visited", lambda: _visited_offline(), NoParentEnvError, r"pass num_visited=V"),
    ("window spec without env", lambda: ObservationWindow(3).transform_input_spec(None), NoParentEnvError, r"not"),
    ("product without env", lambda: LDGBAProduct(_gf_a())(_labels()), NoParentEnvError, r"pass aps=\[\.\.\.\]"),
    # --- checkpoint files: truncated, zeroed or deleted, never loaded as data
    *[
        (
            f"checkpoint {component} {how}",
            lambda how=how, component=component: _damaged_checkpoint(how, component),
            ConfigError,
            rf"{component} (has [\d,]+ bytes where|differs from what was written|is missing).*No usable checkpoint",
        )  # fmt: skip
        for component in ("net/state.pt", "progress/value.json", "replay_buffer/rows.npz", "replay_buffer/cursor.pt")
        for how in ("truncate", "zero", "delete")
    ],
]


def _yardstick(overrides: dict) -> None:
    config = load_config(overrides, DQNConfig)
    model, setting, ldgba = task_world(config.env)
    oracle = Oracle(model, ldgba, gamma=setting.gamma)
    task_yardstick(config, model, ldgba, steps=10, oracle=oracle)


def _start(overrides: dict) -> None:
    from torchrl_ltl.training import start_run

    start_run(load_config(overrides, DQNConfig))


def main() -> int:
    raised = 0
    for name, call, error, match in CASES:
        try:
            call()
        except error as exc:
            if re.search(match, str(exc)):
                raised += 1
                continue
            print(f"wrong message: {name}: {exc}")
        except Exception as exc:  # noqa: BLE001 — reported, then counted as a miss
            print(f"not a project exception: {name}: {type(exc).__name__}: {exc}")
        else:
            print(f"no exception: {name}")
    print(f"{len(CASES)} bad inputs at the public entry points; {raised} raise the expected project exception")
    return 0 if raised == len(CASES) else 1


if __name__ == "__main__":
    sys.exit(main())
