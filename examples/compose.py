"""The pieces by hand: a world, an LTL task, the product env with the agent's memories, a DQN, the oracle ratio.

Run from the repository root:
    python examples/compose.py                  # trains 307,200 frames on a 5 x 5 map, under a minute
    python examples/compose.py --frames 4096    # the same pieces in a few seconds (far from trained)

1. A PL-POMDP world: your own map, with the paper's motion noise (0.9 intended move) and observation noise
   (0.9 correct cell). ``a`` and ``b`` are the places to visit, ``c`` a trap, ``#`` walls.
2. The task as an LTL formula, translated in-process by Spot into an LDGBA.
3. The product env (TorchRL ``TransformedEnv``): world × automaton, a window of 5 observations and the history
   of automaton states, batched.
4. A policy: the paper's dual-LSTM Q-network, trained with TorchRL's collector, replay buffer and DQN loss.
5. Its score: the mean return on fixed-seed episodes over the exact optimum of the fully observable product
   (the oracle), beside a random policy's and the oracle's own.
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import Cell, GridWorld, make_product_env
from torchrl_ltl.evaluation import Oracle, evaluate
from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import DQNLearner, LossConfig, OptimConfig, ReplayConfig, make_replay_buffer

MAP = """
a . . . .
. # # . .
. . c . .
. . . # .
. . . . b
"""
STEPS = 200  # world moves per episode


def batch_keys(actor) -> list:
    """What the DQN loss reads of a transition: the actor's inputs and the action mask at t and t + 1."""
    obs = [*actor.in_keys, "action_mask"]
    return [*obs, "action", *[("next", k) for k in [*obs, "reward", "done", "terminated", "truncated"]]]


def main(frames: int, seed: int = 0) -> dict[str, float]:
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # small networks and envs: one thread is the fastest
    # 1. The world and 2. the task.
    world = GridWorld(MAP, legend={"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)})
    task = LDGBA.from_ltl("GF(a & F b) & G !c", aps=world.model.aps)
    print(f"LDGBA: {task.num_states} state(s), {task.num_sets} acceptance sets, {task.num_eps} ε-jumps")

    # 3. The product env: the frontier reward pays a and b once per round; c ends the episode (rejecting sink).
    env = make_product_env(world, task, num_envs=64, max_steps=STEPS, seed=seed)
    eval_env = make_product_env(world, task, num_envs=64, max_steps=STEPS, seed=1)

    # 4. The dual-LSTM DQN: TorchRL's collector, a replay buffer, and the library's DQN learner.
    actor = make_q_actor("dual_lstm", env)
    egreedy = make_egreedy_module(actor, eps_init=1.0, eps_end=0.05, annealing_num_steps=frames // 8)
    collector = Collector(env, TensorDictSequential(actor, egreedy), frames_per_batch=512, total_frames=frames,
                          auto_register_policy_transforms=False)  # fmt: skip
    # 5-step returns (TorchRL's MultiStepTransform on a [time, env] storage): a or b pays sooner.
    buffer, store = make_replay_buffer(ReplayConfig(size=100_000, batch_size=256), keys=batch_keys(actor), n_steps=5,
                                       gamma=0.99)  # fmt: skip
    learner = DQNLearner(actor, LossConfig(gamma=0.99, target_update="soft", tau=0.01), OptimConfig(lr=1e-3))
    for batch in collector:
        buffer.extend(store(batch))
        egreedy.step(batch.numel())
        if len(buffer) >= 10_000:
            for _ in range(2):
                learner.update(buffer.sample())
    collector.shutdown()

    # 5. Scores on the same 64 fixed-seed episodes, as ratios to the oracle's exact expected return.
    oracle = Oracle(world.model, task, gamma=0.99)
    random_actor = make_q_actor("dual_lstm", env)  # untrained: its greedy actions are as good as random
    scores = {}
    for name, policy in {"DQN": actor, "untrained": random_actor, "oracle": oracle.policy()}.items():
        metrics = evaluate(eval_env, policy, episodes=64, steps=STEPS, seed=1, oracle=oracle)
        scores[name] = metrics["ratio_to_oracle"]
        print(f"{name:>9}: return {metrics['return_mean']:6.1f}  ratio to oracle {metrics['ratio_to_oracle']:.3f}  "
              f"trap rate {metrics['trap_rate']:.2f}")  # fmt: skip
    return scores


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=307_200, help="training frames")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main(args.frames, args.seed)
