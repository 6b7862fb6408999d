"""Decentralised DQN in the paper's two-agent warehouse: two Q-networks that exchange q-state histories.

Usage (from the repository root):
    python recipes/marl_warehouse.py                              # 3 M joint frames, W&B offline without a key
    python recipes/marl_warehouse.py seed=1 logger.backend=csv
    python recipes/marl_warehouse.py network.message=false        # the no-communication ablation
    python recipes/marl_warehouse.py marl_preset=paper            # the authors' settings, 30,000 x 300 steps
    python recipes/marl_warehouse.py resume=true                  # continue an interrupted run

Each agent has its own ``MessageDualLSTMQNet`` (observation window, own q history, the partner's q history;
parameters not shared) inside a ``QValueActor`` with its own mask-aware ε-greedy module. One ``Collector``
steps the batched warehouse stack with ``AgentwisePolicy`` over both; one replay buffer holds the joint
transitions (per-agent entries under ``("agents", ...)``, the shared done at the root); each agent has its
own ``DQNLoss``, target updater and optimiser, fed its slice of every sample (``agent_transitions``). Greedy
evaluations on fixed seeds report the boxes delivered per agent per episode, collisions, and the ratio to
the joint oracle (value iteration on the fully observable joint product).

Every hyper-parameter is in ``recipes/config/marl_warehouse.yaml`` with a comment. The run folder
``runs/<name>/seed<seed>`` receives the checkpoint, ``metrics.json``, ``model.pt``, ``reward_curve.png``,
``paths.png`` and the logger's files (W&B offline run or CSV).

The script reads top to bottom: config checks; world and task; envs; joint oracle; actors and exploration;
replay buffer, losses, target updaters, optimisers; logger; resume; the training loop with evaluations and
checkpoints; final evaluation and outputs.
"""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import RewardSum
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate
from tqdm import tqdm

from torchrl_ltl.automata import LDGBA, REWARD_MODES
from torchrl_ltl.envs import Warehouse, make_warehouse_env, warehouse_automaton
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import JointOracle, evaluate_agents
from torchrl_ltl.evaluation.plots import plot_reward_curves
from torchrl_ltl.evaluation.warehouse_paths import plot_agent_paths, record_agent_paths
from torchrl_ltl.modules import AgentwisePolicy, agent_transitions, make_agent_q_actors, make_egreedy_module
from torchrl_ltl.training import (
    EPSILON_SCHEDULES,
    LOGGER_BACKENDS,
    EpsilonSchedule,
    check_bool,
    check_choice,
    check_float,
    check_int,
    check_known_keys,
    has_checkpoint,
    load_checkpoint,
    log_figure,
    log_model,
    lookup,
    make_logger,
    save_checkpoint,
    seed_everything,
    torch_threads,
)

CONFIG_DIR = Path(__file__).resolve().parent / "config"
LOSS_FUNCTIONS = ("l2", "smooth_l1", "l1")
TARGET_UPDATES = ("hard", "soft")
GROUP = "agents"
#: The paper: 30,000 episodes of 300 steps.
PAPER_EPISODES = 30_000


# ---------------------------------------------------------------------------------------------- config
def check_config(cfg: DictConfig) -> None:
    """Every value the recipe reads, checked up front: a bad one raises ConfigError naming its key."""
    check_known_keys(cfg, OmegaConf.load(CONFIG_DIR / "marl_warehouse.yaml"),
                     source="recipes/config/marl_warehouse.yaml", opaque=("hydra", "defaults"))  # fmt: skip
    check_int(cfg, "seed", minimum=0)
    check_int(cfg, "threads")
    check_bool(cfg, "resume")
    task = lookup(cfg, "env.task")
    if task is not None and (not isinstance(task, str) or not task):
        raise ConfigError(f"env.task={task!r}: expected null (the paper's automaton) or an LTL formula over a, b.")
    check_float(cfg, "env.reward", low=0, low_open=True)
    check_choice(cfg, "env.reward_mode", REWARD_MODES)
    check_int(cfg, "env.history_size")
    check_int(cfg, "env.obs_window")
    max_steps = check_int(cfg, "env.max_steps")
    check_float(cfg, "env.move_success", low=0, high=1)
    check_float(cfg, "env.observe_correct", low=0, high=1)
    num_envs = check_int(cfg, "env.num_envs")
    check_bool(cfg, "network.message")
    for key in ("observation_hidden", "history_hidden", "partner_hidden"):
        check_int(cfg, f"network.{key}")
    check_choice(cfg, "network.history_encoding", ["one_hot", "embedding"])
    cells = lookup(cfg, "network.mlp_cells")
    is_list = OmegaConf.is_list(cells) or isinstance(cells, list)
    if not is_list or not all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in cells):
        raise ConfigError(f"network.mlp_cells={cells!r}: expected a list of positive layer widths, e.g. [32, 16].")
    check_int(cfg, "collector.total_frames", allow_none=True)
    frames_per_batch = check_int(cfg, "collector.frames_per_batch")
    if frames_per_batch % num_envs:
        raise ConfigError(
            f"collector.frames_per_batch={frames_per_batch} is not a multiple of env.num_envs={num_envs}; every "
            "env makes the same number of steps per batch."
        )
    check_choice(cfg, "exploration.schedule", EPSILON_SCHEDULES)
    eps_init = check_float(cfg, "exploration.eps_init", low=0, high=1)
    eps_end = check_float(cfg, "exploration.eps_end", low=0, high=1)
    if eps_end > eps_init:
        raise ConfigError(f"exploration.eps_end={eps_end} exceeds exploration.eps_init={eps_init}; ε only decreases.")
    check_int(cfg, "exploration.annealing_frames")
    check_float(cfg, "exploration.decay_rate", low=0, low_open=True)
    size = check_int(cfg, "buffer.size")
    if check_int(cfg, "buffer.batch_size") > size:
        raise ConfigError(f"buffer.batch_size={cfg.buffer.batch_size} exceeds buffer.size={size}.")
    check_int(cfg, "buffer.learning_starts", minimum=0)
    check_float(cfg, "loss.gamma", low=0, high=1, low_open=True, high_open=True)
    check_bool(cfg, "loss.double_dqn")
    check_choice(cfg, "loss.loss_function", LOSS_FUNCTIONS)
    check_choice(cfg, "loss.target_update", TARGET_UPDATES)
    check_int(cfg, "loss.hard_update_interval")
    check_float(cfg, "loss.tau", low=0, high=1, low_open=True)
    check_float(cfg, "optim.lr", low=0, low_open=True)
    check_float(cfg, "optim.max_grad_norm", low=0, low_open=True, allow_none=True)
    check_int(cfg, "optim.updates_per_batch")
    check_int(cfg, "eval.interval_frames")
    check_int(cfg, "eval.episodes")
    check_int(cfg, "eval.num_envs")
    check_int(cfg, "eval.seed", minimum=0)
    check_int(cfg, "eval.final_episodes", minimum=0)
    check_bool(cfg, "eval.oracle")
    check_choice(cfg, "logger.backend", LOGGER_BACKENDS)
    check_choice(cfg, "logger.offline", ["auto", True, False])
    check_int(cfg, "logger.interval_frames")
    check_bool(cfg, "logger.progress")
    check_int(cfg, "checkpoint.interval_frames", allow_none=True)
    check_bool(cfg, "checkpoint.replay_buffer")
    check_bool(cfg, "outputs.figures")
    path_steps = check_int(cfg, "outputs.path_steps")
    if path_steps > max_steps:
        raise ConfigError(f"outputs.path_steps={path_steps} exceeds env.max_steps={max_steps}, where episodes end.")
    check_int(cfg, "outputs.path_rounds")


# ---------------------------------------------------------------------------------------------- world and task
def build_world_and_task(cfg: DictConfig) -> tuple[Warehouse, LDGBA]:
    """The paper's warehouse map with the config's noise, and each agent's task automaton."""
    world = Warehouse(move_success=cfg.env.move_success, observe_correct=cfg.env.observe_correct)
    ldgba = warehouse_automaton() if cfg.env.task is None else LDGBA.from_ltl(cfg.env.task, aps=world.aps)
    return world, ldgba


def make_env(cfg: DictConfig, world: Warehouse, ldgba: LDGBA, *, num_envs: int, seed: int):
    """The warehouse stack: per-agent products, observation windows, q histories and the partner message."""
    return make_warehouse_env(
        num_envs,
        task=ldgba,
        obs_window=cfg.env.obs_window,
        history_size=cfg.env.history_size,
        reward=cfg.env.reward,
        reward_mode=cfg.env.reward_mode,
        max_steps=cfg.env.max_steps,
        world=world,
        seed=seed,
        device=cfg.device,
    )


def flat_metrics(prefix: str, metrics: dict) -> dict[str, float]:
    """Logger scalars: per-agent tuples become ``<prefix>/<name>_<agent>``."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, (tuple, list)):
            out |= {f"{prefix}/{key}_{i}": v for i, v in enumerate(value)}
        elif isinstance(value, (int, float)) and key != "frames":
            out[f"{prefix}/{key}"] = value
    return out


# ---------------------------------------------------------------------------------------------- training
def train(cfg: DictConfig) -> dict:
    """Runs one experiment; returns the metrics also written to ``run_dir/metrics.json``."""
    wall_start = time.perf_counter()
    check_config(cfg)
    torch.set_num_threads(cfg.threads)
    seed_everything(cfg.seed)
    run_dir = Path(cfg.run_dir)
    checkpoint_dir = run_dir / "checkpoint"
    if has_checkpoint(checkpoint_dir) and not cfg.resume:
        raise ConfigError(
            f"resume=false but {str(checkpoint_dir)!r} holds a checkpoint; pass resume=true to continue that run, "
            "or choose another run_dir (or seed) for a new one."
        )
    if cfg.resume and not has_checkpoint(checkpoint_dir):
        raise ConfigError(f"resume=true but there is no checkpoint in {str(checkpoint_dir)!r} to continue from.")
    run_dir.mkdir(parents=True, exist_ok=True)

    world, ldgba = build_world_and_task(cfg)
    max_steps, gamma = cfg.env.max_steps, cfg.loss.gamma
    total_frames = cfg.collector.total_frames or PAPER_EPISODES * max_steps

    # Envs: one for the collector (with each agent's episode reward for the training curve), one for the
    # evaluations; each keeps its own windows and histories, so they are never shared.
    train_env = make_env(cfg, world, ldgba, num_envs=cfg.env.num_envs, seed=cfg.seed)
    train_env.append_transform(RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]))
    eval_env = make_env(cfg, world, ldgba, num_envs=min(cfg.eval.num_envs, cfg.eval.episodes), seed=cfg.eval.seed)

    # Exact optimum of the fully observable joint product (same task, reward, discount, episode length).
    oracle = None
    if cfg.eval.oracle:
        with torch_threads(1):  # thousands of small sparse products: extra threads only slow them down
            joint = JointOracle(world, ldgba, gamma=gamma, reward=cfg.env.reward, reward_mode=cfg.env.reward_mode)
            oracle = joint.expected(max_steps)

    # One Q-network per agent (parameters not shared), each with its own mask-aware ε-greedy module.
    net_kwargs = {key: cfg.network[key] for key in ("observation_hidden", "history_hidden", "history_encoding")}
    net_kwargs["mlp_cells"] = list(cfg.network.mlp_cells)
    if cfg.network.message:
        net_kwargs["partner_hidden"] = cfg.network.partner_hidden
    actors = make_agent_q_actors(train_env, group=GROUP, message=cfg.network.message, **net_kwargs)
    egreedy = [make_egreedy_module(actor, eps_init=cfg.exploration.eps_init, eps_end=cfg.exploration.eps_end)
               for actor in actors]  # fmt: skip
    explore = AgentwisePolicy([TensorDictSequential(a, e) for a, e in zip(actors, egreedy, strict=True)], group=GROUP)
    greedy = AgentwisePolicy(actors, group=GROUP)
    schedule = EpsilonSchedule(
        cfg.exploration.schedule,
        eps_init=cfg.exploration.eps_init,
        eps_end=cfg.exploration.eps_end,
        annealing_frames=cfg.exploration.annealing_frames,
        total_episodes=max(1, total_frames // max_steps),
        decay_rate=cfg.exploration.decay_rate,
    )

    # One replay buffer of joint transitions: what the agents' losses read, at t and t + 1.
    agent_keys = [*actors[0].in_keys, "action_mask"]
    stored_keys = [(GROUP, k) for k in agent_keys] + [("next", GROUP, k) for k in agent_keys]
    stored_keys += [(GROUP, "action"), ("next", GROUP, "reward")]
    stored_keys += [("next", k) for k in ("done", "terminated", "truncated")]
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.buffer.size, device=cfg.device), batch_size=cfg.buffer.batch_size
    )

    # Per agent: a DQN loss with a delayed target network, its target updater and its optimiser.
    losses, updaters, optimizers = [], [], []
    for actor in actors:
        loss_module = DQNLoss(actor, loss_function=cfg.loss.loss_function, delay_value=True,
                              double_dqn=cfg.loss.double_dqn)  # fmt: skip
        loss_module.make_value_estimator(gamma=gamma)
        if cfg.loss.target_update == "hard":
            updater = HardUpdate(loss_module, value_network_update_interval=cfg.loss.hard_update_interval)
        else:
            updater = SoftUpdate(loss_module, tau=cfg.loss.tau)
        losses.append(loss_module)
        updaters.append(updater)
        optimizers.append(torch.optim.Adam(loss_module.parameters(), lr=cfg.optim.lr))

    # Counters and histories: restored from the checkpoint when resuming.
    progress = {"frames": 0, "episodes": 0, "updates": 0, "seconds": 0.0, "eval_seconds": 0.0}
    evaluations: list[dict] = []
    episode_rewards: list[list[float]] = []  # per finished training episode: each agent's reward
    logger_state = None
    if cfg.resume:
        state = load_checkpoint(checkpoint_dir, buffer if cfg.checkpoint.replay_buffer else None)
        for i in range(len(actors)):
            losses[i].load_state_dict(state["losses"][i])
            optimizers[i].load_state_dict(state["optimizers"][i])
            if isinstance(updaters[i], HardUpdate):
                updaters[i].counter = state["target_counters"][i]
        progress, evaluations, episode_rewards = state["progress"], state["evaluations"], state["episode_rewards"]
        logger_state = state["logger"]
        torch.set_rng_state(state["rng"]["torch"])
        np.random.set_state(state["rng"]["numpy"])
        random.setstate(state["rng"]["python"])
        # In-flight episodes are not part of the checkpoint: the env restarts them with a fresh seed.
        train_env.set_seed(cfg.seed + 1_000_003 * progress["frames"])
    config = OmegaConf.to_container(cfg, resolve=True)
    logger = make_logger(cfg.logger.backend, exp_name=f"{cfg.name}-seed{cfg.seed}", log_dir=run_dir / "logs",
                         project=cfg.logger.project, offline=cfg.logger.offline, config=config,
                         state=logger_state)  # fmt: skip
    seconds_before = progress["seconds"]

    def elapsed() -> float:
        """Wall seconds of this run so far, setup and evaluations included, across resumes."""
        return seconds_before + time.perf_counter() - wall_start

    def checkpoint() -> None:
        save_checkpoint(
            checkpoint_dir,
            {
                "progress": dict(progress, seconds=elapsed()),
                "evaluations": evaluations,
                "episode_rewards": episode_rewards,
                "losses": [loss.state_dict() for loss in losses],
                "optimizers": [opt.state_dict() for opt in optimizers],
                "target_counters": [getattr(u, "counter", 0) for u in updaters],
                "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()},
                "logger": None if logger is None else logger.state_dict(),
                "config": config,
            },
            buffer if cfg.checkpoint.replay_buffer else None,
        )

    def run_evaluation(episodes: int) -> dict:
        start = time.perf_counter()
        out = evaluate_agents(eval_env, greedy, episodes=episodes, steps=max_steps, seed=cfg.eval.seed, oracle=oracle)
        progress["eval_seconds"] += time.perf_counter() - start
        return {"frames": progress["frames"], "episodes_trained": progress["episodes"], "seconds": elapsed(), **out}

    # ------------------------------------------------------------------------------------------ loop
    collector = Collector(
        train_env,
        explore,
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=-1,  # the loop below stops at total_frames (also after a resume)
        device=cfg.device,
        auto_register_policy_transforms=False,
    )
    next_eval = (progress["frames"] // cfg.eval.interval_frames + 1) * cfg.eval.interval_frames
    ckpt_every = cfg.checkpoint.interval_frames
    next_ckpt = None if ckpt_every is None else (progress["frames"] // ckpt_every + 1) * ckpt_every
    next_log = progress["frames"] + cfg.logger.interval_frames
    window_losses: list[list[torch.Tensor]] = [[] for _ in actors]
    window_rewards: list[list[float]] = []
    bar = tqdm(total=total_frames, initial=progress["frames"], unit="frame", disable=not cfg.logger.progress,
               dynamic_ncols=True, desc=cfg.name)  # fmt: skip
    for module in egreedy:
        eps = schedule.apply(module, progress["frames"], progress["episodes"])
    batches = collector if progress["frames"] < total_frames else []  # a finished run resumed: nothing to collect
    for batch in batches:
        progress["frames"] += batch.numel()
        # Episodes that ended in this batch, in the order they ended (batch is [num_envs, T]).
        done = batch["next", "done"].squeeze(-1).T
        finished = batch["next", GROUP, "episode_reward"].squeeze(-1).transpose(0, 1)[done].tolist()
        episode_rewards += finished
        window_rewards += finished
        progress["episodes"] += len(finished)
        buffer.extend(batch.select(*stored_keys).reshape(-1))
        for module in egreedy:
            eps = schedule.apply(module, progress["frames"], progress["episodes"])

        if len(buffer) >= max(cfg.buffer.learning_starts, cfg.buffer.batch_size):
            for _ in range(cfg.optim.updates_per_batch):
                sample = buffer.sample()  # one joint sample; each agent learns from its own slice of it
                for i, (loss_module, updater, optimizer) in enumerate(zip(losses, updaters, optimizers, strict=True)):
                    loss = loss_module(agent_transitions(sample, i, group=GROUP))["loss"]
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    if cfg.optim.max_grad_norm is not None:
                        torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.optim.max_grad_norm)
                    optimizer.step()
                    updater.step()
                    window_losses[i].append(loss.detach())
            progress["updates"] += cfg.optim.updates_per_batch

        if progress["frames"] >= next_log:
            metrics = {"train/epsilon": eps, "train/episodes": progress["episodes"],
                       "train/updates": progress["updates"], "time/seconds": elapsed()}  # fmt: skip
            for i, agent_losses in enumerate(window_losses):
                if agent_losses:
                    metrics[f"train/loss_{i}"] = float(torch.stack(agent_losses).mean())
            if window_rewards:
                for i, value in enumerate(np.mean(window_rewards, axis=0).tolist()):
                    metrics[f"train/episode_reward_{i}"] = value
            if logger is not None:
                logger.log_metrics(metrics, step=progress["frames"])
            window_losses, window_rewards = [[] for _ in actors], []
            next_log = progress["frames"] + cfg.logger.interval_frames

        if progress["frames"] >= next_eval or progress["frames"] >= total_frames:
            evaluations.append(run_evaluation(cfg.eval.episodes))
            next_eval = (progress["frames"] // cfg.eval.interval_frames + 1) * cfg.eval.interval_frames
            if logger is not None:
                logger.log_metrics(flat_metrics("eval", evaluations[-1]), step=progress["frames"])
            tqdm.write(_summary(evaluations[-1]))

        if next_ckpt is not None and progress["frames"] >= next_ckpt:
            checkpoint()
            next_ckpt = (progress["frames"] // ckpt_every + 1) * ckpt_every

        last = evaluations[-1] if evaluations else {}
        recent = np.mean(episode_rewards[-20:], axis=0).tolist() if episode_rewards else None
        bar.update(batch.numel())
        bar.set_postfix(reward="-" if recent is None else "/".join(f"{r:.0f}" for r in recent), eps=f"{eps:.3f}",
                        boxes="/".join(f"{d:.1f}" for d in last.get("delivered", ())) or "-")  # fmt: skip
        if progress["frames"] >= total_frames:
            break
    bar.close()
    collector.shutdown()
    train_seconds = elapsed()
    if ckpt_every is not None:
        checkpoint()

    # ------------------------------------------------------------------------------------------ outputs
    final = run_evaluation(cfg.eval.final_episodes) if cfg.eval.final_episodes else None
    torch.save({"actors": [actor.state_dict() for actor in actors], "config": config}, run_dir / "model.pt")
    metrics = {
        "name": cfg.name,
        "seed": cfg.seed,
        "config": config,
        "oracle": oracle,
        "frames": progress["frames"],
        "episodes": progress["episodes"],
        "updates": progress["updates"],
        "train_seconds": train_seconds,
        "eval_seconds": progress["eval_seconds"],
        "final": final,
        "evaluations": evaluations,
        "episode_rewards": [[round(r, 2) for r in rewards] for rewards in episode_rewards],
    }
    if cfg.outputs.figures:
        team = [sum(rewards) for rewards in episode_rewards]
        curve = plot_reward_curves({"team (agent 0 + agent 1)": team},
                                   oracle=None if oracle is None else oracle["return_mean"],
                                   title=f"{cfg.name}, seed {cfg.seed}: training episodes (ε-greedy)",
                                   ylabel="team reward per episode")  # fmt: skip
        curve.savefig(run_dir / "reward_curve.png", dpi=120)
        path_env = make_env(cfg, world, ldgba, num_envs=1, seed=cfg.eval.seed)
        paths = record_agent_paths(path_env, greedy, steps=cfg.outputs.path_steps, seed=cfg.eval.seed)
        delivered = [int(d) for d in np.asarray(paths.delivered).sum(0)]
        title = (f"{cfg.name}: greedy paths, agent 0 red, agent 1 yellow; boxes delivered {delivered} "
                 f"in {len(paths.states) - 1} steps")  # fmt: skip
        figure = plot_agent_paths(world, paths, rounds=cfg.outputs.path_rounds, title=title)
        figure.savefig(run_dir / "paths.png", dpi=120)
        log_figure(logger, "figures/reward_curve", curve, step=progress["frames"])
        log_figure(logger, "figures/paths", figure, step=progress["frames"])
    if logger is not None:
        if final is not None:
            logger.log_metrics(flat_metrics("final", final), step=progress["frames"])
        log_model(logger, run_dir / "model.pt", f"{cfg.name}-seed{cfg.seed}-model",
                  metadata={"frames": progress["frames"]})  # fmt: skip
        logger.shutdown()
    with open(run_dir / "metrics.json", "w") as f:
        json.dump(metrics, f, indent=1)
    return metrics


def _summary(evaluation: dict) -> str:
    delivered = "/".join(f"{d:.2f}" for d in evaluation["delivered"])
    ratio = evaluation.get("delivered_ratio")
    return (f"eval frames={evaluation['frames']} seconds={evaluation['seconds']:.0f} boxes/agent={delivered} "
            f"ratio={'-' if ratio is None else f'{ratio:.3f}'} collisions={evaluation['collisions']}")  # fmt: skip


@hydra.main(config_path="config", config_name="marl_warehouse", version_base="1.3")
def main(cfg: DictConfig) -> None:
    metrics = train(cfg)
    final = metrics["final"] or (metrics["evaluations"] or [{}])[-1]
    summary = {k: final.get(k) for k in ("delivered", "oracle_delivered", "delivered_ratio", "collisions")}
    print(json.dumps({"name": metrics["name"], "seed": metrics["seed"], "frames": metrics["frames"],
                      "train_seconds": round(metrics["train_seconds"], 1), **summary}))  # fmt: skip


if __name__ == "__main__":
    main()
