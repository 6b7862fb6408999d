"""examples/minigrid_ltl.py: the bring-your-own-env stack on MiniGrid, ε-jumps that leave the MiniGrid agent alone."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest
import torch

pytest.importorskip("minigrid")

from torchrl.collectors import Collector  # noqa: E402
from torchrl.envs import Compose, GymWrapper, ParallelEnv, SerialEnv, TransformedEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from torchrl_ltl.automata import LDGBA  # noqa: E402
from torchrl_ltl.envs import HoldWrapper  # noqa: E402
from torchrl_ltl.transforms import AutomatonHistory, Labeller, LDGBAProduct, ObservationWindow  # noqa: E402

EXAMPLE = runpy.run_path(str(Path(__file__).resolve().parents[2] / "examples" / "minigrid_ltl.py"))
# FG !lava | GF red: from q0, ε-jump 0 commits to "never lava again", ε-jump 1 to "red forever".
EPS_TASK = "FG !lava | GF red"


def _stack(base) -> TransformedEnv:
    task = LDGBA.from_ltl(EPS_TASK, aps=EXAMPLE["APS"])
    return TransformedEnv(
        HoldWrapper(base),
        Compose(
            Labeller(EXAMPLE["tile_labels"], aps=EXAMPLE["APS"], in_keys=["tile"]),
            LDGBAProduct(task),
            ObservationWindow(3),
            AutomatonHistory(3),
        ),  # fmt: skip
    )


class _Worlds:
    """Makes MiniGrid worlds and keeps their gymnasium envs, to look at the agent itself."""

    def __init__(self) -> None:
        self.gym_envs = []

    def __call__(self) -> GymWrapper:
        gym_env = EXAMPLE["TileObservation"](EXAMPLE["TwoTilesEnv"]())
        self.gym_envs.append(gym_env.unwrapped)
        return GymWrapper(gym_env, categorical_action_encoding=True)

    def agents(self, n: int = 1) -> list[tuple]:
        """Cell, heading and step count of the last ``n`` envs made (SerialEnv first makes one for its specs)."""
        return [(tuple(e.agent_pos), int(e.agent_dir), int(e.step_count)) for e in self.gym_envs[-n:]]


def test_an_epsilon_action_leaves_the_minigrid_agent_where_it_was():
    worlds = _Worlds()
    env = _stack(worlds())
    td = env.reset()
    assert td["action_mask"].tolist() == [True, True, True, True, True]  # 3 moves, 2 ε-jumps from q0
    td["action"] = torch.tensor(2)  # forward: the agent moves
    td = env.step(td)["next"].clone()
    moved = worlds.agents()
    assert moved[0][0] == (2, 1) and moved[0][2] == 1
    td["action"] = torch.tensor(3)  # ε-jump 0
    out = env.step(td)["next"]
    assert worlds.agents() == moved  # same cell, heading and MiniGrid step count: the world was not stepped
    assert out["epsilon_step"].item() and out["q"].item() != td["q"].item()
    assert torch.equal(out["observation"], td["observation"]) and out["reward"].item() == 0.0
    assert out["q_history"][-1].item() == out["q"].item()
    assert torch.equal(out["observation_window"], td["observation_window"])  # the window froze


def test_epsilon_rows_are_held_in_a_batch_and_in_a_collector():
    worlds = _Worlds()
    env = _stack(SerialEnv(2, worlds))
    td = env.reset()
    before = worlds.agents(2)
    td["action"] = torch.tensor([4, 2])  # row 0 jumps, row 1 moves forward
    out = env.step(td)["next"]
    after = worlds.agents(2)
    assert after[0] == before[0] and after[1] != before[1]
    assert out["epsilon_step"].tolist() == [True, False] and out["q"][0] != td["q"][0]

    def policy(td):
        # Row 0 takes an ε-jump whenever one is allowed, else turns; row 1 always moves forward.
        mask = td["action_mask"]
        jump = torch.where(mask[:, 3:].any(-1), 3 + mask[:, 3:].float().argmax(-1), torch.zeros(2, dtype=torch.long))
        return td.set("action", torch.stack([jump[0], torch.tensor(2)]))

    collector = Collector(_stack(SerialEnv(2, _Worlds())), policy, frames_per_batch=20, total_frames=20,
                          auto_register_policy_transforms=False)  # fmt: skip
    batch = next(iter(collector))
    collector.shutdown()
    held = batch["next", "epsilon_step"]
    assert held[0].any() and not held[1].any()
    for key in ("observation", "tile"):
        assert torch.equal(batch["next", key][held], batch[key][held]), key
    assert (batch["next", "q"][held] != batch["q"][held]).all()


def test_the_stack_passes_check_env_specs_single_serial_parallel():
    check_env_specs(_stack(EXAMPLE["make_world"]()), seed=0)
    check_env_specs(_stack(SerialEnv(2, EXAMPLE["make_world"])), seed=0)
    env = _stack(ParallelEnv(2, EXAMPLE["make_world"], mp_start_method="fork"))
    try:
        check_env_specs(env, seed=0)
    finally:
        env.close(raise_if_closed=False)


def test_the_example_runs_for_a_few_steps():
    scores = EXAMPLE["main"](frames=512, episodes=16)
    assert set(scores) == {"DQN", "untrained", "DQN_ratio", "untrained_ratio", "frames", "seconds"}
    assert 0.0 <= scores["DQN"] <= 1.0 and 0.0 <= scores["untrained"] <= 1.0 and scores["frames"] == 512
    assert 0.0 <= scores["DQN_ratio"] <= 1.05  # the oracle is the optimum of the fully observable product


def test_the_oracle_room_is_minigrids_room():
    # Moves read off MiniGrid: forward from the start reaches the red tile in 3 steps; lava absorbs.
    model = EXAMPLE["room_model"]()
    state = int(model.initial.argmax())
    for _ in range(3):
        state = int(model.transitions[state, 2].argmax())
    values, probs = model.label_distribution()
    red = 1 << EXAMPLE["APS"].index("red")
    assert dict(zip(values[state].tolist(), probs[state].tolist(), strict=True)) == pytest.approx({red: 0.9, 0: 0.1})
