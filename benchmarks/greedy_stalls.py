"""Where a grid run's greedy policy wastes its moves: the moves that leave the agent in its cell, per checkpoint.

Usage:
    python benchmarks/greedy_stalls.py --run runs/time_to_quality/task2_static_q_spot/seed2 \
        [--frames 266240 286720 307200] [--out FILE.json]

A move into a wall or an obstacle leaves the agent where it was (with the grid's slip probabilities), and with
γ = 0.99 it costs only about 1 % of the value, within the Q-network's errors: a greedy policy that pushes into a
wall at some observation may do so until a slip moves it. For each checkpoint of the run
(``<run>/checkpoint/checkpoint-<frames>``; ``checkpoint.interval_frames`` and ``checkpoint.keep_last`` keep
them) and for the oracle, on the run's evaluation episodes (``eval.episodes`` of the paper's length, seed
``eval.seed``): the return and its ratio to the oracle's, the share of moves that stay in the cell, the
episodes with a stay of 20 moves or more in a row, and the (cell, automaton state) pairs where most of the
stays happen. Moves after an episode's end (the trap) are not counted.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from torchrl_ltl.evaluation import Oracle
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import DQNConfig, RunCheckpoint, load_config
from torchrl_ltl.training.worlds import make_task_env, task_world, window_features

LONG_STAY = 20  # moves in a row in one cell that count as a stall


def stalls(env, policy, *, episodes: int, steps: int, seed: int) -> dict:
    """Greedy rollouts of ``policy``: return, stay share, stalled episodes, where the stays are."""
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        td = env.reset()
        returns = torch.zeros(episodes, dtype=torch.float64)
        active = torch.ones(episodes, dtype=torch.bool)
        run = torch.zeros(episodes, dtype=torch.long)
        longest = torch.zeros(episodes, dtype=torch.long)
        stays, moves, where = 0, 0, Counter()
        for _ in range(steps):
            td = env.step(policy(td))
            nxt = td["next"]
            returns += nxt["reward"].reshape(-1).double() * active
            stayed = (nxt["state"] == td["state"]).reshape(-1) & active
            stays, moves = stays + int(stayed.sum()), moves + int(active.sum())
            where.update(zip(td["state"][stayed].tolist(), td["q"][stayed].tolist(), strict=True))
            run = torch.where(stayed, run + 1, 0)
            longest = torch.maximum(longest, run)
            active &= ~nxt["done"].reshape(-1)
            td = step_mdp(td)
    return {
        "return_mean": float(returns.mean()),
        "stay_share": stays / moves,
        "stalled_episodes": int((longest >= LONG_STAY).sum()),
        "longest_stay": int(longest.max()),
        "stays_at": [[cell, q, n] for (cell, q), n in where.most_common(5)],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="a recipes/dqn.py run folder of a grid experiment")
    parser.add_argument("--frames", type=int, nargs="*", help="checkpoints to read; default: every one there")
    parser.add_argument("--out", type=Path, help="write the figures as JSON")
    args = parser.parse_args()

    config = load_config(RunCheckpoint.read(RunCheckpoint.newest_usable(args.run), "config"), DQNConfig)
    model, setting, ldgba = task_world(config.env)
    episodes, steps, seed = config.eval.episodes, config.eval.steps or setting.max_steps, config.eval.seed
    env = make_task_env(config.env, model, ldgba, num_envs=episodes, max_steps=steps, seed=seed, memory=None)
    actor = make_q_actor(str(config.network.kind), env, **config.network.sizes(),
                         observation_features=window_features(config.env, model))  # fmt: skip
    oracle = Oracle(model, ldgba, gamma=setting.gamma, reward=config.env.reward,
                    reward_mode=str(config.env.reward_mode))  # fmt: skip
    rows = {"oracle": stalls(env, oracle.policy(), episodes=episodes, steps=steps, seed=seed)}
    checkpoints = sorted((args.run / "checkpoint").glob("checkpoint-*"))
    wanted = None if not args.frames else set(args.frames)
    for checkpoint in checkpoints:
        frames = int(checkpoint.name.split("-")[-1])
        if wanted is not None and frames not in wanted:
            continue
        loss = RunCheckpoint.read(checkpoint, "learners")["learners"][0]["loss"]
        prefix = "value_network_params."
        actor.load_state_dict({k[len(prefix) :]: v for k, v in loss.items() if k.startswith(prefix)}, strict=False)
        rows[frames] = stalls(env, actor, episodes=episodes, steps=steps, seed=seed)
    oracle_return = rows["oracle"]["return_mean"]
    print(f"{args.run}: {episodes} episodes of {steps} moves, seed {seed}")
    header = ["policy", "return over the oracle's (same episodes)", "moves that stay", "episodes stalled >= 20 moves",
              "most stays at (cell, q): moves"]  # fmt: skip
    print("| " + " | ".join(header) + " |\n" + "|---" * len(header) + "|")
    for name, row in rows.items():
        at = ", ".join(f"({cell}, {q}): {n}" for cell, q, n in row["stays_at"][:3])
        print(f"| {name} | {row['return_mean'] / oracle_return:.3f} | {row['stay_share']:.1%} | "
              f"{row['stalled_episodes']} | {at} |")  # fmt: skip
    if args.out is not None:
        args.out.write_text(json.dumps({str(k): v for k, v in rows.items()}, indent=1))


if __name__ == "__main__":
    main()
