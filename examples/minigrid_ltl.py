"""An LTL task on your own env: a MiniGrid room, labelled by a Labeller, trained with the library's DQN pieces.

Run from the repository root (needs the ``minigrid`` extra: ``pip install -e ".[minigrid]"``):
    python examples/minigrid_ltl.py                  # trains 120,000 frames, a few minutes on one CPU thread
    python examples/minigrid_ltl.py --frames 2048    # the same pieces in seconds (far from trained)

1. The world is a MiniGrid env as any user has it: a 6 x 6 room with a red and a blue floor tile and two lava
   cells; the agent turns left, right or moves forward and sees a 5 x 5 egocentric view (partial observation).
   MiniGrid ends the episode in lava; nothing else in MiniGrid knows about the task.
2. TorchRL's ``GymWrapper`` makes it a TorchRL env; ``SerialEnv`` batches 16 copies, ``HoldWrapper`` lets the
   product hold a row still.
3. ``Labeller`` is the PL-POMDP's labelling function: ``red`` / ``blue`` from the tile under the agent, each
   detected with probability 0.9 when the agent stands on it (dynamic label noise), ``lava`` always (static).
4. The task, ``GF red & GF blue & G !lava``: patrol the two tiles, never touch lava. Spot keeps it as one
   automaton state with two acceptance sets; ``LDGBAProduct``'s frontier reward pays each tile once per round,
   and the agent's memories are the observation window and the history of (state, tiles seen this round).
5. The paper's dual-LSTM DQN learns it. An episode succeeds when it completes a round (both tiles seen) within
   MiniGrid's 40 steps without lava; success rates of the trained policy and of the untrained network, and
   their mean returns over the oracle's: the exact optimum of the fully observable product, by value
   iteration on the room written as a PL-POMDP (each move read off MiniGrid).
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np
import torch
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Floor, Lava
from minigrid.minigrid_env import MiniGridEnv
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import Compose, GymWrapper, SerialEnv, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import PLPOMDP, HoldWrapper
from torchrl_ltl.evaluation import Oracle
from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import DQNLearner, LossConfig, OptimConfig, ReplayConfig, make_replay_buffer
from torchrl_ltl.transforms import AutomatonHistory, Labeller, LDGBAProduct, ObservationWindow

TASK = "GF red & GF blue & G !lava"
APS = ("red", "blue", "lava")
STEPS = 40  # MiniGrid's episode length
DETECTION = 0.9  # probability that a tile is detected when the agent stands on it
GAMMA = 0.95


class TwoTilesEnv(MiniGridEnv):
    """A 6 x 6 room (4 x 4 inside): red tile top right, blue tile bottom left, lava on the diagonal between."""

    def __init__(self, **kwargs) -> None:
        super().__init__(
            mission_space=MissionSpace(mission_func=lambda: "visit red and blue, avoid lava"),
            grid_size=6,
            max_steps=STEPS,
            agent_view_size=5,
            see_through_walls=True,
            **kwargs,
        )
        self.action_space = gymnasium.spaces.Discrete(3)  # left, right, forward

    def _gen_grid(self, width: int, height: int) -> None:
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        self.put_obj(Floor("red"), 4, 1)
        self.put_obj(Floor("blue"), 1, 4)
        self.put_obj(Lava(), 2, 2)
        self.put_obj(Lava(), 3, 3)
        self.agent_pos, self.agent_dir = (1, 1), 0


class TileObservation(gymnasium.ObservationWrapper):
    """The agent's view as float features, and the tile under the agent (privileged, for the labeller only)."""

    TILES = {("floor", "red"): 1, ("floor", "blue"): 2, ("lava", "red"): 3}

    def __init__(self, env: MiniGridEnv) -> None:
        super().__init__(env)
        view = env.observation_space["image"].shape
        self.observation_space = gymnasium.spaces.Dict(
            observation=gymnasium.spaces.Box(0.0, 1.0, (int(np.prod(view)),), np.float32),
            tile=gymnasium.spaces.Box(0, 3, (1,), np.int64),
        )

    def observation(self, observation: dict) -> dict:
        under = self.unwrapped.grid.get(*self.unwrapped.agent_pos)
        tile = 0 if under is None else self.TILES.get((under.type, under.color), 0)
        features = observation["image"].reshape(-1).astype(np.float32) / 10.0
        return {"observation": features, "tile": np.asarray([tile], dtype=np.int64)}


def tile_labels(tile: torch.Tensor) -> torch.Tensor:
    """Per-proposition probabilities ``[*B, 3]``: red and blue detected with 0.9 on their tile, lava always."""
    tile = tile.squeeze(-1)
    on = torch.stack([tile == 1, tile == 2, tile == 3], -1).float()
    return on * torch.tensor([DETECTION, DETECTION, 1.0])


def room_model() -> PLPOMDP:
    """The room as a PL-POMDP over (cell, heading), each move read off MiniGrid itself: the oracle's exact model.

    Only the oracle uses it (value iteration on the fully observable product): the agent sees MiniGrid's view.
    Lava cells absorb (MiniGrid ends the episode there; the product's rejecting sink ends it first).
    """
    room = TwoTilesEnv()
    room.reset(seed=0)
    states = [((x, y), d) for y in range(1, 5) for x in range(1, 5) for d in range(4)]
    index = {state: i for i, state in enumerate(states)}
    transitions = torch.zeros(len(states), 3, len(states), dtype=torch.float64)
    labels = {}
    for i, (cell, heading) in enumerate(states):
        tile = room.grid.get(*cell)
        kind = None if tile is None else (tile.type, tile.color)
        if kind == ("lava", "red"):
            transitions[i, :, i] = 1.0
            labels[i] = {("lava",): 1.0}
            continue
        if kind is not None:
            name = kind[1]  # the red or the blue floor tile, detected with probability DETECTION
            labels[i] = {(name,): DETECTION, (): 1.0 - DETECTION}
        for action in range(3):
            room.agent_pos, room.agent_dir, room.step_count = cell, heading, 0
            room.step(action)
            transitions[i, action, index[(tuple(int(v) for v in room.agent_pos), int(room.agent_dir))]] = 1.0
    initial = torch.zeros(len(states), dtype=torch.float64)
    initial[index[((1, 1), 0)]] = 1.0
    return PLPOMDP(transitions, torch.eye(len(states)), labels, initial, aps=APS)


def make_world() -> GymWrapper:
    return GymWrapper(TileObservation(TwoTilesEnv()), categorical_action_encoding=True)


def make_env(num_envs: int, task: LDGBA, seed: int) -> TransformedEnv:
    """Your env, labelled, times the task automaton, with the agent's memories: the whole bring-your-own stack."""
    product = LDGBAProduct(task)
    env = TransformedEnv(
        HoldWrapper(SerialEnv(num_envs, make_world)),
        Compose(
            Labeller(tile_labels, aps=APS, in_keys=["tile"]),
            product,
            ObservationWindow(3),
            # With several acceptance sets, which tiles this round has seen is part of the automaton state.
            AutomatonHistory(3, visited_key="visited" if product.tables.num_visited > 1 else None),
        ),
    )
    env.set_seed(seed)
    return env


def score(env: TransformedEnv, policy, episodes: int, seed: int) -> tuple[float, float]:
    """``(success rate, mean return)`` of greedy episodes on fixed seeds, each scored up to its first done.

    An episode succeeds when it completes a round (the frontier paid every acceptance set) without lava.
    """
    product = env.transform[1]
    needed = product.ldgba.num_sets * product.reward
    returns, trapped_all = [], []
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        while len(returns) * env.batch_size[0] < episodes:
            td = env.reset()
            active = torch.ones(env.batch_size, dtype=torch.bool)
            paid = torch.zeros(env.batch_size)
            trapped = torch.zeros(env.batch_size, dtype=torch.bool)
            while active.any():
                td = env.step(policy(td))
                nxt = td["next"]
                paid += nxt["reward"].squeeze(-1) * active  # MiniGrid pays nothing here: the task reward only
                trapped |= active & (nxt["q"] == product.ldgba.sink)
                active &= ~nxt["done"].squeeze(-1)
                td = step_mdp(td)
            returns.append(paid)
            trapped_all.append(trapped)
    paid, trapped = torch.cat(returns)[:episodes].double(), torch.cat(trapped_all)[:episodes]
    return float(((paid >= needed) & ~trapped).double().mean()), float(paid.mean())


def batch_keys(actor) -> list:
    obs = [*actor.in_keys, "action_mask"]
    return [*obs, "action", *[("next", k) for k in [*obs, "reward", "done", "terminated", "truncated"]]]


def main(frames: int, seed: int = 0, episodes: int = 160) -> dict[str, float]:
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    task = LDGBA.from_ltl(TASK, aps=APS)
    print(f"{TASK}: LDGBA with {task.num_states} states, {task.num_eps} ε-jumps")
    env, eval_env = make_env(16, task, seed), make_env(16, task, seed + 1)

    actor = make_q_actor("dual_lstm", env)
    untrained = make_q_actor("dual_lstm", env)
    egreedy = make_egreedy_module(actor, eps_init=1.0, eps_end=0.05, annealing_num_steps=frames // 2)
    collector = Collector(env, TensorDictSequential(actor, egreedy), frames_per_batch=256, total_frames=frames,
                          auto_register_policy_transforms=False)  # fmt: skip
    buffer, store = make_replay_buffer(ReplayConfig(size=50_000, batch_size=128), keys=batch_keys(actor), n_steps=3,
                                       gamma=GAMMA)  # fmt: skip
    learner = DQNLearner(actor, LossConfig(gamma=GAMMA, target_update="soft", tau=0.01), OptimConfig(lr=1e-3))
    start = time.perf_counter()
    for batch in collector:
        buffer.extend(store(batch))
        egreedy.step(batch.numel())
        if len(buffer) >= 2_000:
            for _ in range(2):
                learner.update(buffer.sample())
    collector.shutdown()
    seconds = time.perf_counter() - start

    # The oracle: the optimal policy of the fully observable product (same task, reward, discount, 40 moves).
    oracle = Oracle(room_model(), task, gamma=GAMMA).expected(STEPS)["return_mean"]
    print(f"trained on {frames:,} frames in {seconds:.0f} s; oracle's expected return {oracle:.1f}")
    scores = {}
    for name, policy in {"DQN": actor, "untrained": untrained}.items():
        success, mean_return = score(eval_env, policy, episodes, seed=seed + 1)
        scores[name], scores[f"{name}_ratio"] = success, mean_return / oracle
        print(f"{name:>9}: success rate {success:.3f}, return {mean_return:.1f}, ratio to oracle "
              f"{mean_return / oracle:.3f} over {episodes} episodes")  # fmt: skip
    eval_env.close()
    return {**scores, "frames": frames, "seconds": seconds}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120_000, help="training frames")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main(args.frames, args.seed)
