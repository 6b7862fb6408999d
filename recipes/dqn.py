"""DQN on the paper's grid worlds and office: an LTL task, partial observability, a dual-LSTM Q-network.

Usage (from the repository root):
    python recipes/dqn.py --config-name quickstart                   # Task 2 with Spot's LDGBA, about two minutes
    python recipes/dqn.py --config-name task2_static_label           # the same task with the label history
    python recipes/dqn.py --config-name goal_lstm seed=1 logger.backend=csv
    python recipes/dqn.py --config-name task2_static_q preset=paper  # the authors' learning settings
    python recipes/dqn.py --config-name task2_static_q resume=true   # continue an interrupted run
    python recipes/dqn.py --config-name task2_static_q --cfg job     # print the composed config
    python recipes/dqn.py --config-name quickstart collector.kind=multi_sync collector.workers=2  # 2 processes

Every hyper-parameter, its default and its range is in ``torchrl_ltl.training.DQNConfig`` (the schema of
``recipes/config/dqn.yaml``); each experiment (``recipes/config/<experiment>.yaml``) sets its world, task and
memories on top, the grid-world ones over the learning settings of ``recipes/config/grid.yaml``. The run folder
``runs/<name>/seed<seed>`` receives ``checkpoint/``, ``best_policy/``, ``metrics.json``, ``model.pt`` (the best
evaluated policy, scored by the final evaluation on held-out episodes), the reward curve and path figures and
the logger's files (W&B offline run or CSV). SIGINT / SIGTERM stop the run with a checkpoint; ``resume=true``
continues it.

The script reads top to bottom: config and run folder; world and task automaton; envs; oracle and yardstick;
Q-network and ε-greedy policy; replay buffer, learner, collector; the training loop; final evaluation and outputs.
"""

from __future__ import annotations

import math
import sys
from functools import partial

import hydra
import torch
from omegaconf import DictConfig
from tensordict.nn import TensorDictSequential

from torchrl_ltl.evaluation import Oracle, evaluate
from torchrl_ltl.evaluation.plots import paper_score, plot_grid_path, plot_reward_curves, record_path
from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import (
    DQNConfig,
    DQNLearner,
    EnvFactory,
    Trainer,
    load_config,
    make_automaton_shaping,
    make_collector,
    make_replay_buffer,
    make_schedule,
    make_task_env,
    report,
    run_length,
    start_run,
    task_world,
    task_yardstick,
    torch_threads,
    window_features,
)

#: The evaluation metrics printed after each evaluation and in the final summary line.
SUMMARY = ("return_mean", "ratio_to_oracle", "ratio_to_yardstick", "trap_rate")


def train(cfg: DictConfig) -> dict:
    """Runs one experiment; returns the metrics also written to ``run_dir/metrics.json``."""
    config = load_config(cfg, DQNConfig)
    run = start_run(config)  # threads, seeds, run folder, the checkpoint to resume from

    # World, task and episode settings; null values take the paper's (model.metadata["paper"]).
    model, setting, ldgba = task_world(config.env)
    max_steps = config.env.max_steps or setting.max_steps
    config.loss.gamma = config.loss.discount(setting.gamma)  # the learner's; the oracle keeps the task's
    total_frames = run_length(config)  # collector.total_frames, or the paper's episodes x episode length
    eval_steps = config.eval.steps or setting.max_steps  # scored at the paper's length unless told otherwise

    # Envs: the collector's (with the episode return for the training curve), built where they are stepped
    # (this process, or each worker with its share of the envs and its own seed), and one for evaluation.
    # Each keeps its own window / history state, so they are never shared.
    # A recurrent network's memory state travels in the envs' tensordicts (network.memory()).
    memory = config.network.memory()

    def make_env(num_envs: int, seed: int, world=model, task=ldgba, steps=max_steps):
        return make_task_env(config.env, world, task, num_envs=num_envs, max_steps=steps, seed=seed,
                             device=config.device, memory=memory)  # fmt: skip

    train_envs = EnvFactory(partial(make_task_env, config.env, model, ldgba, max_steps=max_steps, device=config.device,
                                    memory=memory),
                            num_envs=config.env.num_envs, seed=config.seed, episode_return="reward")  # fmt: skip
    train_env = train_envs()  # the networks' shapes; the sync collector steps it
    eval_env = make_env(min(config.eval.num_envs, config.eval.episodes), config.eval.seed, steps=eval_steps)

    # Exact optimum of the fully observable product (the task's reward and discount, the evaluations' length).
    oracle = oracle_return = None
    if config.eval.oracle:
        with torch_threads(1):  # value iteration is thousands of tiny ops: extra threads only slow it down
            oracle = Oracle(model, ldgba, gamma=setting.gamma, reward=config.env.reward,
                            reward_mode=str(config.env.reward_mode))  # fmt: skip
            oracle_return = oracle.expected(eval_steps)["return_mean"]

    # What an agent that sees only observations, its moves and q reaches: the QMDP policy over the exact belief,
    # on the final evaluation's episodes, where that belief is tractable (eval.yardstick).
    yardstick = task_yardstick(config, model, ldgba, steps=eval_steps, oracle=oracle)
    yardstick_return = yardstick.get("return_mean")

    # Q-network wired to the env's specs, greedy actor + mask-aware ε-greedy exploration.
    # On config.device with the envs and the replay buffer, so that no batch changes device on the way.
    actor = make_q_actor(str(config.network.kind), train_env, **config.network.sizes(),
                         observation_features=window_features(config.env, model)).to(config.device)  # fmt: skip
    egreedy = make_egreedy_module(actor, eps_init=config.exploration.eps_init, eps_end=config.exploration.eps_end)
    egreedy = egreedy.to(config.device)
    schedule = make_schedule(config.exploration, total_frames=total_frames, max_steps=max_steps)

    # Replay buffer of what the loss reads (observations and masks at t and t + 1), the DQN learner
    # (loss, delayed target network, target updates, Adam) and the collector.
    obs_keys = [*actor.in_keys, "action_mask"]
    keys = [*obs_keys, "action", *[("next", k) for k in [*obs_keys, "reward", "done", "terminated", "truncated"]]]
    keys += config.privileged_keys()  # the true state, for the learner only (state head, belief_qmdp's Q*)
    # loss.shaping / loss.sink_penalty: the learner's targets also pay for progress through the automaton and for
    # entering the rejecting sink (the env's reward stays the task's).
    shaping = None
    if config.loss.shaping:
        shaping = make_automaton_shaping(model, ldgba, scale=config.loss.shaping, gamma=config.loss.gamma,
                                         reward_mode=str(config.env.reward_mode))  # fmt: skip
    buffer, store = make_replay_buffer(config.buffer, keys=keys, n_steps=config.loss.n_steps, gamma=config.loss.gamma,
                                       device=config.device, shaping=shaping, sink_penalty=config.loss.sink_penalty,
                                       sequence_length=config.sequence_length())  # fmt: skip
    learner = DQNLearner(actor, config.loss, config.optim, num_states=model.num_states)
    collector = make_collector(train_envs, TensorDictSequential(actor, egreedy), config.collector, device=config.device,
                               env=train_env)  # fmt: skip

    # The training loop: logging, evaluations (the best policy kept), checkpoints, SIGINT/SIGTERM.
    def evaluate_greedy(episodes: int, seed: int) -> dict:
        return evaluate(eval_env, actor, episodes=episodes, steps=eval_steps, seed=seed, oracle=oracle_return,
                        yardstick=yardstick_return)  # fmt: skip

    trainer = Trainer(config, run, collector=collector, buffer=buffer, store=store, learners=[learner],
                      explorers=[egreedy], schedule=schedule, total_frames=total_frames, evaluate=evaluate_greedy,
                      score_key="ratio_to_oracle", describe=SUMMARY, best_policy=actor)  # fmt: skip
    result = trainer.run()
    if result.signal is not None:
        return {"signal": result.signal, "frames": result.progress["frames"]}

    # Outputs: the final evaluation (held-out episodes of the best evaluated policy), model, metrics, figures.
    final, final_last = trainer.final_evaluation()
    torch.save({"actor": actor.state_dict(), "config": run.record}, run.run_dir / "model.pt")
    score = paper_score(result.episode_returns, block=setting.curve_block)
    metrics = {
        "name": config.name, "seed": config.seed, "config": run.record, "oracle_return": oracle_return,
        "yardstick": yardstick, "discounts": {"task": setting.gamma, "learner": config.loss.gamma},
        "paper_result": config.paper_result, **{k: result.progress[k] for k in ("frames", "episodes", "updates")},
        "train_seconds": result.train_seconds, "eval_seconds": result.progress["eval_seconds"],
        "stopped_early": result.stopped_early, "final": final, "final_last": final_last, "best": result.best,
        "resumes": result.resumes, "evaluations": result.evaluations,
        "train_paper_score": score if math.isfinite(score) else None,
        "episode_returns": [round(r, 2) for r in result.episode_returns],
    }  # fmt: skip
    figures = {}
    if config.outputs.figures:
        paper = None if config.paper_result is None else {config.name: config.paper_result}
        title = f"{config.name}, seed {config.seed}: training episodes (ε-greedy)"
        figures["reward_curve"] = plot_reward_curves({config.name: result.episode_returns}, oracle=oracle_return,
                                                     paper=paper, title=title)  # fmt: skip
    if config.outputs.figures and "grid" in model.metadata:  # the office's path: recipes/bullet_office.py
        # The path figure starts where the paper's verification runs start, when it says.
        path_model, _, path_ldgba = task_world(config.env, start=setting.eval_start)
        path = record_path(make_env(1, config.eval.seed, path_model, path_ldgba), actor,
                           steps=config.outputs.path_steps or max_steps, seed=config.eval.seed)  # fmt: skip
        title = f"{config.name}: greedy path, reward {path.reward:,.0f}"
        figures["path"] = plot_grid_path(model.metadata["grid"], path, title=title)
    return trainer.finish(metrics, figures)


@hydra.main(config_path="config", config_name="quickstart", version_base="1.3")
def main(cfg: DictConfig) -> None:
    sys.exit(report(train(cfg), SUMMARY))


if __name__ == "__main__":
    main()
