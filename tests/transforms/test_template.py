"""TorchRL's transform test template (``TransformBase`` in TorchRL's test/transforms) over every transform.

Each transform runs on a library world (a ``PLPOMDPEnv``, or the warehouse for the per-agent message) and,
where it makes sense, on a plain gymnasium env brought in through TorchRL's ``GymEnv`` with a ``Labeller``
and a ``HoldWrapper`` in front: single, serial and parallel envs pass ``check_env_specs``; offline calls
(no env, inside a ``Compose``, before a module, on replay-buffer samples) reproduce what the env wrote.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import Compose, EnvBase, GymEnv, ParallelEnv, SerialEnv, Transform, TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import HoldWrapper, PLPOMDPEnv, WarehouseEnv, warehouse_automaton
from torchrl_ltl.errors import NoParentEnvError
from torchrl_ltl.transforms import (
    AutomatonHistory,
    LabelHistory,
    Labeller,
    LDGBAProduct,
    ObservationWindow,
    PartnerMessage,
    PreviousAction,
)

A = "agents"
ABS = ("a", "b")
WAREHOUSE_KEYS = ("label", "action", "q", "visited", "action_mask", "accepting", "epsilon_step", "hold", "reward")


def fg_a_or_gf_b() -> LDGBA:
    """FG a | GF b: q0 has two ε-jumps (to q1: stay in a; to q2: visit b forever)."""
    delta = [[0, 0, 0, 0], [3, 1, 3, 1], [2, 2, 2, 2], [3, 3, 3, 3]]
    marks = [[0, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]]
    return LDGBA(list(ABS), delta, marks, eps=[[1, 2], [], [], []])


def gf_a_gf_b() -> LDGBA:
    """GF a & GF b, one state with two acceptance sets: the frontier tracks visited sets."""
    return LDGBA(list(ABS), [[0, 0, 0, 0]], [[0, 1, 2, 3]], num_sets=2)


def label_world() -> PLPOMDPEnv:
    """Action ``l`` moves to state ``l``, labelled ``l`` and observed exactly; 6 moves an episode."""
    n = 4
    transitions = torch.zeros(n, n, n, dtype=torch.float64)
    transitions[:, torch.arange(n), torch.arange(n)] = 1.0
    start = torch.zeros(n, dtype=torch.float64)
    start[0] = 1.0
    labels = (torch.arange(n)[:, None], torch.ones(n, 1, dtype=torch.float64))
    from torchrl_ltl.envs import PLPOMDP

    return PLPOMDPEnv(PLPOMDP(transitions, torch.eye(n), labels, start, aps=ABS), num_envs=3, max_steps=6, seed=0)


def cart_labels(observation: torch.Tensor) -> torch.Tensor:
    """CartPole: ``a`` when the cart is left of the centre, ``b`` when the pole leans right."""
    return torch.stack([observation[..., 0] < 0, observation[..., 2] > 0], -1)


def cartpole() -> EnvBase:
    return GymEnv("CartPole-v1", categorical_action_encoding=True)


def warehouse() -> WarehouseEnv:
    return WarehouseEnv(2, max_steps=8, seed=0)


def agent_product(**kwargs) -> LDGBAProduct:
    return LDGBAProduct(warehouse_automaton(), **{f"{k}_key": (A, k) for k in WAREHOUSE_KEYS}, **kwargs)


@dataclass
class World:
    """A base env: ``make()`` one env; ``hold``: wrap in HoldWrapper; ``labeller``: label it first."""

    make: Callable[[], EnvBase]
    hold: bool
    labeller: bool
    num_actions: int
    agents: bool = False


WORLDS = {
    "world": World(label_world, hold=False, labeller=False, num_actions=4),
    "gym": World(cartpole, hold=True, labeller=True, num_actions=2),
    "warehouse": World(warehouse, hold=False, labeller=False, num_actions=5, agents=True),
}


@dataclass
class Case:
    """A transform under test: what goes before it, itself (online and offline), what it writes."""

    before: Callable[[World], list[Transform]]
    make: Callable[[World, bool], Transform]  # (world, offline) -> transform
    keys: tuple
    worlds: tuple[str, ...]


def _labeller() -> Labeller:
    return Labeller(cart_labels, aps=ABS)


def _front(world: World) -> list[Transform]:
    return [_labeller()] if world.labeller else []


def _with_product(task: Callable[[], LDGBA]) -> Callable[[World], list[Transform]]:
    def before(world: World) -> list[Transform]:
        if world.agents:
            return [agent_product()]
        return [*_front(world), LDGBAProduct(task())]

    return before


def _product(world: World, offline: bool) -> LDGBAProduct:
    if world.agents:
        return agent_product(**({"aps": ABS, "num_actions": world.num_actions} if offline else {}))
    return LDGBAProduct(fg_a_or_gf_b(), **({"aps": ABS, "num_actions": world.num_actions} if offline else {}))


def _visited_history(world: World, offline: bool) -> AutomatonHistory:
    return AutomatonHistory(3, visited_key="visited", num_visited=4 if offline else None)


CASES = {
    "Labeller": Case(lambda w: [], lambda w, off: _labeller(), ("label",), ("gym",)),
    "LDGBAProduct": Case(_front, _product, ("q", "action_mask", "accepting", "epsilon_step"), ("world", "gym")),
    "ObservationWindow": Case(
        _with_product(fg_a_or_gf_b), lambda w, off: ObservationWindow(3), ("observation_window",), ("world", "gym")
    ),
    "PreviousAction": Case(
        _with_product(fg_a_or_gf_b),
        lambda w, off: PreviousAction(w.num_actions),
        ("observation_and_action",),
        ("world", "gym"),
    ),
    "AutomatonHistory": Case(
        _with_product(fg_a_or_gf_b), lambda w, off: AutomatonHistory(3), ("q_history",), ("world", "gym")
    ),
    "AutomatonHistory-visited": Case(_with_product(gf_a_gf_b), _visited_history, ("q_history",), ("world", "gym")),
    "LabelHistory": Case(_front, lambda w, off: LabelHistory(3), ("label_history",), ("world", "gym")),
    "PartnerMessage": Case(
        lambda w: [agent_product(), AutomatonHistory(3, (A, "q"), (A, "q_history"))],
        lambda w, off: PartnerMessage(),
        ((A, "partner_q_history"),),
        ("warehouse",),
    ),
}
PARAMS = [pytest.param(name, world, id=f"{name}-{world}") for name, case in CASES.items() for world in case.worlds]


def _base(world: World, batched: Callable | None = None) -> EnvBase:
    env = world.make() if batched is None else batched(2, world.make)
    return HoldWrapper(env) if world.hold else env


def _stack(name: str, world_name: str, base: EnvBase | None = None) -> TransformedEnv:
    world, case = WORLDS[world_name], CASES[name]
    base = _base(world) if base is None else base
    return TransformedEnv(base, Compose(*case.before(world), case.make(world, False)))


def _policy(env: EnvBase, seed: int = 0):
    """Uniform over allowed actions where there is a mask, else the env's random action."""
    generator = torch.Generator().manual_seed(seed)
    action_key = env.action_keys[0]
    mask_key = (*action_key[:-1], "action_mask") if isinstance(action_key, tuple) else "action_mask"

    def act(td: TensorDictBase) -> TensorDictBase:
        mask = td.get(mask_key, None)
        if mask is None:
            return env.rand_action(td)
        flat = mask.reshape(-1, mask.shape[-1]).float()
        return td.set(action_key, torch.multinomial(flat, 1, generator=generator).reshape(mask.shape[:-1]))

    return act


def _rollout(env: EnvBase, steps: int = 10) -> TensorDictBase:
    torch.manual_seed(0)
    env.set_seed(0)
    return env.rollout(steps, _policy(env), break_when_any_done=False)


def _check(env: EnvBase) -> None:
    try:
        check_env_specs(env, seed=0)
    finally:
        env.close(raise_if_closed=False)


def _offline(name: str, world_name: str) -> Transform:
    return CASES[name].make(WORLDS[world_name], True)


def _first_step(td: TensorDictBase, keys) -> TensorDictBase:
    """The root of a reset, without what the transform under test wrote."""
    return td.exclude("next", *keys)


def _transition(td: TensorDictBase, keys) -> TensorDictBase:
    """A stored transition, without what the transform under test wrote into ``"next"``."""
    return td.exclude(*[("next", k) for k in keys])


@pytest.mark.parametrize(("name", "world"), PARAMS)
class TestTransformTemplate:
    def test_single_trans_env_check(self, name, world):
        _check(_stack(name, world))

    def test_serial_trans_env_check(self, name, world):
        _check(SerialEnv(2, partial(_stack, name, world)))

    def test_parallel_trans_env_check(self, name, world):
        _check(ParallelEnv(2, partial(_stack, name, world), mp_start_method="fork"))

    def test_trans_serial_env_check(self, name, world):
        _check(_stack(name, world, _base(WORLDS[world], SerialEnv)))

    def test_trans_parallel_env_check(self, name, world):
        parallel = lambda n, make: ParallelEnv(n, make, mp_start_method="fork")  # noqa: E731
        env = _stack(name, world, _base(WORLDS[world], parallel))
        _check(env)

    def test_transform_no_env(self, name, world):
        # A first step (no "next") and a stored transition, each rebuilt from what the env wrote.
        data = _rollout(_stack(name, world))
        keys = CASES[name].keys
        first = _offline(name, world)(_first_step(data[..., 0], keys))
        for key in keys:
            assert torch.equal(first[key], data[..., 0][key]), key
        later = _offline(name, world)(_transition(data[..., 4], keys))
        for key in keys:
            assert torch.equal(later["next", key], data[..., 4]["next", key]), key

    def test_transform_compose(self, name, world):
        data = _rollout(_stack(name, world))
        keys = CASES[name].keys
        out = Compose(_offline(name, world))(_transition(data[..., 3], keys))
        for key in keys:
            assert torch.equal(out["next", key], data[..., 3]["next", key]), key

    def test_transform_env(self, name, world):
        env = _stack(name, world)
        td = env.reset()
        for key in CASES[name].keys:
            assert env.observation_spec[key].is_in(td[key]), key
        td = env.step(_policy(env)(td))
        for key in CASES[name].keys:
            assert env.observation_spec[key].is_in(td["next", key]), key
        _semantics(name, td)

    def test_transform_model(self, name, world):
        data = _rollout(_stack(name, world))
        key = CASES[name].keys[0]
        first = data[..., 0]
        dims = first.get(key).dim() - (first.batch_dims + (1 if isinstance(key, tuple) else 0))

        def read(x: torch.Tensor) -> torch.Tensor:
            return x.float().flatten(-dims).sum(-1) if dims else x.float()

        model = nn.Sequential(
            _offline(name, world),
            TensorDictModule(read, [key], [key[:-1] + ("read",) if isinstance(key, tuple) else "read"]),
        )
        out = model(_first_step(first, CASES[name].keys))
        read_key = key[:-1] + ("read",) if isinstance(key, tuple) else "read"
        assert torch.equal(out[read_key], read(first[key]))

    @pytest.mark.parametrize("rbclass", [ReplayBuffer, TensorDictReplayBuffer])
    def test_transform_rb(self, name, world, rbclass):
        data = _rollout(_stack(name, world)).reshape(-1)
        keys = [("next", k) for k in CASES[name].keys]
        rb = rbclass(storage=LazyTensorStorage(len(data)))
        rb.extend(data.exclude(*keys))
        rb.append_transform(_offline(name, world))
        sample, info = rb.sample(8, return_info=True)
        for key in keys:
            assert torch.equal(sample[key], data[key][info["index"]]), key

    def test_transform_inverse(self, name, world):
        transform = _offline(name, world)
        data = _rollout(_stack(name, world))[..., 0].exclude("next")
        out = transform.inv(data.clone())
        if name != "LDGBAProduct":  # only the product has an inverse: ε actions become a held move 0
            assert (out == data).all()
            return
        action = data["action"]
        jump = action >= WORLDS[world].num_actions
        assert torch.equal(out["hold"], jump) and torch.equal(out["action"], action.masked_fill(jump, 0))


def _semantics(name: str, td: TensorDictBase) -> None:
    """What each transform promises, checked on one real step."""
    nxt = td["next"]
    if name == "Labeller":
        expected = (cart_labels(nxt["observation"]).long() * torch.tensor([1, 2])).sum(-1)
        assert torch.equal(nxt["label"], expected)
    elif name == "LDGBAProduct":
        held = nxt["epsilon_step"]
        assert torch.equal(held, td["action"] >= td["action_mask"].shape[-1] - 2)
        assert (nxt["observation"][held] == td["observation"][held]).all()
    elif name == "ObservationWindow":
        moved = ~nxt["epsilon_step"]
        assert torch.equal(nxt["observation_window"][..., -1, :][moved], nxt["observation"][moved])
    elif name == "PreviousAction":
        moved, width = ~nxt["epsilon_step"], nxt["observation"].shape[-1]
        assert torch.equal(nxt["observation_and_action"][..., :width], nxt["observation"])
        move = nxt["observation_and_action"][..., width:]
        assert torch.equal(move[moved].argmax(-1), td["action"][moved]) and (move[moved].sum(-1) == 1).all()
        assert torch.equal(move[~moved], td["observation_and_action"][..., width:][~moved])
    elif name.startswith("AutomatonHistory"):
        visited = nxt.get("visited", torch.zeros_like(nxt["q"]))
        value = nxt["q"] * (4 if "visited" in nxt.keys() else 1) + visited
        assert torch.equal(nxt["q_history"][..., -1], value)
    elif name == "LabelHistory":
        label = nxt["label"]
        assert torch.equal(nxt["label_history"][..., -1][label != 0], label[label != 0])
    elif name == "PartnerMessage":
        assert torch.equal(nxt[A, "partner_q_history"], nxt[A, "q_history"].flip(1))


@pytest.mark.parametrize(
    "make",
    [
        lambda: ObservationWindow(3),
        lambda: AutomatonHistory(3),
        lambda: LabelHistory(3),
        lambda: AutomatonHistory(3, visited_key="visited"),
        lambda: Labeller(cart_labels, aps=ABS),
    ],
)
def test_spec_hooks_without_env_raise_a_project_error(make):
    transform = make()
    with pytest.raises(NoParentEnvError, match="not attached to an env"):
        transform.transform_input_spec(cartpole().input_spec)


def test_visited_history_offline_needs_num_visited():
    history = AutomatonHistory(3, visited_key="visited")
    td = TensorDict({"q": torch.zeros(2, dtype=torch.long), "visited": torch.ones(2, dtype=torch.long)}, [2])
    with pytest.raises(NoParentEnvError, match="pass num_visited=V"):
        history(td)
    assert AutomatonHistory(3, visited_key="visited", num_visited=4)(td)["q_history"][:, -1].tolist() == [1, 1]
