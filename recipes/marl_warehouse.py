"""Decentralised DQN in the paper's two-agent warehouse: two Q-networks that exchange q-state histories.

Usage (from the repository root):
    python recipes/marl_warehouse.py                              # 3 M joint frames, W&B offline without a key
    python recipes/marl_warehouse.py seed=1 logger.backend=csv
    python recipes/marl_warehouse.py network.message=false        # the no-communication ablation
    python recipes/marl_warehouse.py marl_preset=paper            # the authors' settings, 30,000 x 300 steps
    python recipes/marl_warehouse.py resume=true                  # continue an interrupted run

Each agent has its own ``MessageDualLSTMQNet`` (observation window, own q history, the partner's q history;
parameters not shared) inside a ``QValueActor`` with its own mask-aware ε-greedy module. One collector
steps the batched warehouse stack with ``AgentwisePolicy`` over both; one replay buffer holds the joint
transitions (per-agent entries under ``("agents", ...)``, the shared done at the root); each agent has its
own ``DQNLearner`` (loss, target network, optimiser), fed its slice of every sample. Greedy evaluations on
fixed seeds report the boxes delivered per agent per episode, collisions, and the ratio to the joint oracle
(value iteration on the fully observable joint product); the final one also the ratio to the team yardstick
(``TeamBeliefPolicy``: QMDP over the exact belief of both agents' pooled percepts, on the same episodes).

Every hyper-parameter, its default and its range is in ``torchrl_ltl.training.WarehouseConfig`` (the schema
of ``recipes/config/marl_warehouse.yaml``). The run folder ``runs/<name>/seed<seed>`` receives
``checkpoint/``, ``best_policy/``, ``metrics.json``, ``model.pt``, ``reward_curve.png``, ``paths.png`` and
the logger's files.

The script reads top to bottom: config and run folder; world and task; envs; joint oracle; actors and
exploration; replay buffer, learners, collector; the training loop; final evaluation and outputs.
"""

from __future__ import annotations

import sys
from functools import partial

import hydra
import numpy as np
import torch
from omegaconf import DictConfig
from tensordict.nn import TensorDictSequential

from torchrl_ltl.evaluation import JointOracle, TeamBeliefPolicy, evaluate_agents
from torchrl_ltl.evaluation.plots import plot_reward_curves
from torchrl_ltl.evaluation.warehouse_paths import plot_agent_paths, record_agent_paths
from torchrl_ltl.modules import AgentwisePolicy, agent_transitions, make_agent_q_actors, make_egreedy_module
from torchrl_ltl.training import (
    DQNLearner,
    EnvFactory,
    Trainer,
    WarehouseConfig,
    load_config,
    make_collector,
    make_replay_buffer,
    make_schedule,
    make_warehouse_stack,
    report,
    run_length,
    start_run,
    torch_threads,
    warehouse_world,
)

GROUP = "agents"
#: The evaluation metrics printed after each evaluation and in the final summary line.
SUMMARY = ("delivered", "oracle_delivered", "delivered_ratio", "delivered_ratio_to_yardstick", "collisions")


def train(cfg: DictConfig) -> dict:
    """Runs one experiment; returns the metrics also written to ``run_dir/metrics.json``."""
    config = load_config(cfg, WarehouseConfig)
    run = start_run(config)  # threads, seeds, run folder, the checkpoint to resume from

    world, ldgba = warehouse_world(config.env)
    max_steps = config.env.max_steps
    config.loss.gamma = config.loss.discount(config.env.gamma)  # the learner's; the oracle keeps the task's
    total_frames = run_length(config)  # collector.total_frames, or the paper's 30,000 episodes x 300 steps

    # Envs: one for the collector (with each agent's episode reward for the training curve), one for the
    # evaluations; each keeps its own windows and histories, so they are never shared.
    # The collector's are built where they are stepped (this process, or each worker with its share and seed).
    make_env = partial(make_warehouse_stack, config.env, world, ldgba, device=config.device)
    train_envs = EnvFactory(make_env, num_envs=config.env.num_envs, seed=config.seed, episode_return=(GROUP, "reward"))
    train_env = train_envs()  # the networks' shapes; the sync collector steps it
    eval_env = make_env(num_envs=min(config.eval.num_envs, config.eval.episodes), seed=config.eval.seed)

    # Exact optimum of the fully observable joint product (same task, reward, discount, episode length).
    joint = oracle = None
    if config.eval.oracle:
        with torch_threads(1):  # thousands of small sparse products: extra threads only slow them down
            joint = JointOracle(world, ldgba, gamma=config.env.gamma, reward=config.env.reward,
                                reward_mode=str(config.env.reward_mode))  # fmt: skip
            oracle = joint.expected(max_steps)

    # One Q-network per agent (parameters not shared), each with its own mask-aware ε-greedy module.
    # On config.device with the envs and the replay buffer, so that no batch changes device on the way.
    actors = make_agent_q_actors(train_env, group=GROUP, message=config.network.message, **config.network.sizes())
    actors = [actor.to(config.device) for actor in actors]
    eps = {"eps_init": config.exploration.eps_init, "eps_end": config.exploration.eps_end}
    egreedy = [make_egreedy_module(actor, **eps).to(config.device) for actor in actors]
    explore = AgentwisePolicy([TensorDictSequential(a, e) for a, e in zip(actors, egreedy, strict=True)], group=GROUP)
    greedy = AgentwisePolicy(actors, group=GROUP)
    schedule = make_schedule(config.exploration, total_frames=total_frames, max_steps=max_steps)

    # One replay buffer of joint transitions (what the agents' losses read, at t and t + 1); per agent a DQN
    # learner fed its own slice of every sample; the collector.
    agent_keys = [*actors[0].in_keys, "action_mask"]
    keys = [(GROUP, k) for k in agent_keys] + [("next", GROUP, k) for k in agent_keys]
    keys += [(GROUP, "action"), ("next", GROUP, "reward"), *[("next", k) for k in ("done", "terminated", "truncated")]]
    buffer, store = make_replay_buffer(config.buffer, keys=keys, n_steps=config.loss.n_steps, gamma=config.loss.gamma,
                                       reward_key=(GROUP, "reward"), device=config.device)  # fmt: skip
    learners = [DQNLearner(actor, config.loss, config.optim, select=partial(agent_transitions, agent=i, group=GROUP))
                for i, actor in enumerate(actors)]  # fmt: skip
    collector = make_collector(train_envs, explore, config.collector, device=config.device, env=train_env)

    # The training loop: logging, evaluations (the best pair of policies kept), checkpoints, SIGINT/SIGTERM.
    def evaluate_greedy(episodes: int, seed: int) -> dict:
        return evaluate_agents(eval_env, greedy, episodes=episodes, steps=max_steps, seed=seed, oracle=oracle)

    trainer = Trainer(config, run, collector=collector, buffer=buffer, store=store, learners=learners,
                      explorers=egreedy, schedule=schedule, total_frames=total_frames, evaluate=evaluate_greedy,
                      score_key="delivered_ratio", describe=SUMMARY, best_policy=torch.nn.ModuleList(actors),
                      return_key=(GROUP, "episode_reward"))  # fmt: skip
    result = trainer.run()
    if result.signal is not None:
        return {"signal": result.signal, "frames": result.progress["frames"]}

    # Outputs: the final evaluation (held-out episodes of the best evaluated policies), models, metrics, figures.
    final, final_last = trainer.final_evaluation()
    # The team yardstick on the same held-out episodes: QMDP over the exact belief of both agents' pooled percepts,
    # what a team that shares everything it perceives reaches (eval.yardstick).
    yardstick = None
    if final is not None and joint is not None and config.eval.yardstick is not False:
        with torch_threads(1):
            yardstick = evaluate_agents(eval_env, TeamBeliefPolicy(joint), episodes=config.eval.final_episodes,
                                        steps=max_steps, seed=config.eval.final_seed, oracle=oracle)  # fmt: skip
        if sum(yardstick["delivered"]) > 0:
            final["delivered_ratio_to_yardstick"] = sum(final["delivered"]) / sum(yardstick["delivered"])
        if yardstick["return_mean"] > 0:
            final["ratio_to_yardstick"] = final["return_mean"] / yardstick["return_mean"]
    torch.save({"actors": [actor.state_dict() for actor in actors], "config": run.record}, run.run_dir / "model.pt")
    metrics = {
        "name": config.name, "seed": config.seed, "config": run.record, "oracle": oracle, "yardstick": yardstick,
        "discounts": {"task": config.env.gamma, "learner": config.loss.gamma},
        **{k: result.progress[k] for k in ("frames", "episodes", "updates")}, "train_seconds": result.train_seconds,
        "eval_seconds": result.progress["eval_seconds"], "final": final, "final_last": final_last, "best": result.best,
        "resumes": result.resumes,
        "evaluations": result.evaluations,
        "episode_rewards": [[round(r, 2) for r in rewards] for rewards in result.episode_returns],
    }  # fmt: skip
    if not config.outputs.figures:
        return trainer.finish(metrics)
    team = [sum(rewards) for rewards in result.episode_returns]
    title = f"{config.name}, seed {config.seed}: training episodes (ε-greedy)"
    curve = plot_reward_curves({"team (agent 0 + agent 1)": team}, title=title, ylabel="team reward per episode",
                               oracle=None if oracle is None else oracle["return_mean"])  # fmt: skip
    paths = record_agent_paths(make_env(num_envs=1, seed=config.eval.seed), greedy, steps=config.outputs.path_steps,
                               seed=config.eval.seed)  # fmt: skip
    delivered = [int(d) for d in np.asarray(paths.delivered).sum(0)]
    title = (f"{config.name}: greedy paths, agent 0 red, agent 1 yellow; boxes delivered {delivered} "
             f"in {len(paths.states) - 1} steps")  # fmt: skip
    figure = plot_agent_paths(world, paths, rounds=config.outputs.path_rounds, title=title)
    return trainer.finish(metrics, {"reward_curve": curve, "paths": figure})


@hydra.main(config_path="config", config_name="marl_warehouse", version_base="1.3")
def main(cfg: DictConfig) -> None:
    sys.exit(report(train(cfg), SUMMARY))


if __name__ == "__main__":
    main()
