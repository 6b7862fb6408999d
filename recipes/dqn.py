"""DQN on the paper's grid worlds and office: an LTL task, partial observability, a dual-LSTM Q-network.

Usage (from the repository root):
    python recipes/dqn.py                                        # Task 2, static events, q history
    python recipes/dqn.py --config-name goal_lstm                # go-to-goal, LSTM over the window only
    python recipes/dqn.py --config-name task2_static_q seed=1 logger.backend=csv
    python recipes/dqn.py --config-name task2_static_q preset=paper    # the authors' learning settings
    python recipes/dqn.py --config-name task2_static_q resume=true     # continue an interrupted run
    python recipes/dqn.py --config-name office_task1_4dir              # the 4x4 office (office_task{1,2}_{4,1}dir)

Every hyper-parameter is in ``recipes/config/dqn.yaml`` with a comment; each experiment config
(``recipes/config/<experiment>.yaml``) sets its world, task and memories on top of it. The run folder
``runs/<name>/seed<seed>`` receives the checkpoint, ``metrics.json``, ``model.pt``, the reward-curve and
path figures and the logger's files (W&B offline run or CSV).

The script reads top to bottom: config checks; world and task automaton; envs; Q-network and ε-greedy
policy; collector, replay buffer, loss, target updates, optimiser; logger; resume; the training loop with
evaluations and checkpoints; final evaluation and outputs.
"""

from __future__ import annotations

import json
import math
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
from torchrl.envs import MultiStepTransform, RewardSum
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate
from tqdm import tqdm

from torchrl_ltl.automata import AUTHORS_AUTOMATA, LDGBA, REWARD_MODES, authors_automaton
from torchrl_ltl.envs import (
    DYNAMIC_MODELS,
    OBSERVATION_SETTINGS,
    OFFICE_TASKS,
    PAPER_GRIDWORLDS,
    make_product_env,
    office_model,
    paper_gridworld,
)
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import Oracle, evaluate
from torchrl_ltl.evaluation.plots import paper_score, plot_grid_path, plot_reward_curves, record_path
from torchrl_ltl.modules import Q_NET_KINDS, make_egreedy_module, make_q_actor
from torchrl_ltl.training import (
    EPSILON_SCHEDULES,
    LOGGER_BACKENDS,
    EpsilonSchedule,
    check_bool,
    check_choice,
    check_float,
    check_int,
    has_checkpoint,
    load_checkpoint,
    log_figure,
    log_model,
    lookup,
    make_logger,
    save_checkpoint,
    torch_threads,
)
from torchrl_ltl.transforms import EPSILON_MODES

CONFIG_DIR = Path(__file__).resolve().parent / "config"
LOSS_FUNCTIONS = ("l2", "smooth_l1", "l1")
TARGET_UPDATES = ("hard", "soft")
OFFICE = "office"  # env.world of the 4x4 office (office_model); the other worlds are paper_gridworld's


# ---------------------------------------------------------------------------------------------- config
def check_config(cfg: DictConfig) -> None:
    """Every value the recipe reads, checked up front: a bad one raises ConfigError naming its key."""
    _check_known_keys(cfg)
    check_int(cfg, "seed", minimum=0)
    check_int(cfg, "threads")
    check_bool(cfg, "resume")
    world = check_choice(cfg, "env.world", [*PAPER_GRIDWORLDS, OFFICE])
    dynamic = check_choice(cfg, "env.dynamic", [None, *DYNAMIC_MODELS])
    if (world == "task_dynamic") != (dynamic is not None):
        raise ConfigError(
            f"env.dynamic={dynamic!r} with env.world={world!r}: task_dynamic needs env.dynamic "
            f"({' or '.join(DYNAMIC_MODELS)}); the other worlds have static events (env.dynamic=null)."
        )
    task = lookup(cfg, "env.task")
    if not isinstance(task, str) or not task:
        raise ConfigError(f"env.task={task!r}: expected a task name of the world or an LTL formula.")
    if check_choice(cfg, "env.automaton", ["spot", "authors"]) == "authors" and task not in AUTHORS_AUTOMATA:
        raise ConfigError(
            f"env.automaton=authors with env.task={task!r}: the authors' automata exist for {sorted(AUTHORS_AUTOMATA)} "
            "only; use env.automaton=spot."
        )
    check_float(cfg, "env.reward", low=0, low_open=True)
    check_choice(cfg, "env.reward_mode", REWARD_MODES)
    epsilon = check_choice(cfg, "env.epsilon", EPSILON_MODES)
    epsilon_prob = check_float(cfg, "env.epsilon_prob", low=0, high=1, allow_none=True)
    if epsilon == "action" and epsilon_prob is not None:
        raise ConfigError(
            f"env.epsilon_prob={epsilon_prob!r} applies only to env.epsilon=random (the env jumps at random); "
            "with env.epsilon=action the agent chooses the ε-jumps. Set env.epsilon_prob=null."
        )
    history = check_choice(cfg, "env.history", ["q", "label", None])
    check_int(cfg, "env.history_size")
    check_int(cfg, "env.obs_window")
    max_steps = check_int(cfg, "env.max_steps", allow_none=True)
    num_envs = check_int(cfg, "env.num_envs")
    _check_office(cfg, world, task)
    kind = check_choice(cfg, "network.kind", Q_NET_KINDS)
    if (kind == "dual_lstm") != (history is not None):
        raise ConfigError(
            f"env.history={history!r} with network.kind={kind!r}: the dual LSTM reads a history (env.history=q or "
            "label), the baselines read the observation window only (env.history=null)."
        )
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
    check_float(cfg, "loss.gamma", low=0, high=1, low_open=True, high_open=True, allow_none=True)
    check_bool(cfg, "loss.double_dqn")
    check_choice(cfg, "loss.loss_function", LOSS_FUNCTIONS)
    check_int(cfg, "loss.n_steps")
    check_choice(cfg, "loss.target_update", TARGET_UPDATES)
    check_int(cfg, "loss.hard_update_interval")
    check_float(cfg, "loss.tau", low=0, high=1, low_open=True)
    check_float(cfg, "optim.lr", low=0, low_open=True)
    check_float(cfg, "optim.max_grad_norm", low=0, low_open=True, allow_none=True)
    check_int(cfg, "optim.updates_per_batch")
    check_int(cfg, "eval.interval_frames")
    check_int(cfg, "eval.episodes")
    eval_steps = check_int(cfg, "eval.steps", allow_none=True)
    if eval_steps is not None and max_steps is not None and eval_steps > max_steps:
        raise ConfigError(f"eval.steps={eval_steps} exceeds env.max_steps={max_steps}, where episodes end.")
    check_int(cfg, "eval.num_envs")
    check_int(cfg, "eval.seed", minimum=0)
    check_int(cfg, "eval.final_episodes", minimum=0)
    check_float(cfg, "eval.stop_ratio", low=0, low_open=True, allow_none=True)
    check_bool(cfg, "eval.oracle")
    check_choice(cfg, "logger.backend", LOGGER_BACKENDS)
    check_choice(cfg, "logger.offline", ["auto", True, False])
    check_int(cfg, "logger.interval_frames")
    check_bool(cfg, "logger.progress")
    check_int(cfg, "checkpoint.interval_frames", allow_none=True)
    check_bool(cfg, "checkpoint.replay_buffer")
    check_bool(cfg, "outputs.figures")
    check_int(cfg, "outputs.path_steps", allow_none=True)
    check_float(cfg, "paper_result", allow_none=True)


def _check_office(cfg: DictConfig, world: str, task: str) -> None:
    """The office's own keys: an observation setting, one of its two tasks, Spot's automaton."""
    setting = check_choice(cfg, "env.observation_setting", [None, *OBSERVATION_SETTINGS])
    if (world == OFFICE) != (setting is not None):
        raise ConfigError(
            f"env.observation_setting={setting!r} with env.world={world!r}: the office needs one of "
            f"{list(OBSERVATION_SETTINGS)}; the grid worlds have none (env.observation_setting=null)."
        )
    if world != OFFICE:
        return
    if task not in OFFICE_TASKS:
        raise ConfigError(
            f"env.task={task!r} with env.world=office: expected one of {list(OFFICE_TASKS)} (the task also "
            "picks the start cell)."
        )
    if cfg.env.automaton != "spot":
        raise ConfigError(
            f"env.automaton={cfg.env.automaton!r} with env.world=office: the authors' automata are the grid "
            "tasks'; use env.automaton=spot."
        )


def _check_known_keys(cfg: DictConfig) -> None:
    """A key the base config does not have would be silently ignored (a typo in an experiment file)."""
    base = OmegaConf.load(CONFIG_DIR / "dqn.yaml")

    def walk(node, prefix: str) -> None:
        for key, value in node.items():
            dotted = f"{prefix}{key}"
            if dotted == "hydra":
                continue
            if OmegaConf.select(base, dotted, default="<missing>") == "<missing>":
                raise ConfigError(f"unknown config key {dotted!r}; the known keys are those of recipes/config/dqn.yaml")
            if isinstance(value, DictConfig) and key not in ("dual_lstm", "lstm", "cnn", "mlp"):
                walk(value, f"{dotted}.")

    walk(cfg, "")


# ---------------------------------------------------------------------------------------------- world and task
def build_world_and_task(cfg: DictConfig, start=None):
    """The world (``start`` overrides its start distribution), its PaperSetting and the task automaton."""
    if cfg.env.world == OFFICE:
        model = office_model(cfg.env.observation_setting, task=cfg.env.task, start=start)
    else:
        model = paper_gridworld(cfg.env.world, dynamic=cfg.env.dynamic, start=start)
    setting = model.metadata["paper"]
    formula = setting.tasks.get(cfg.env.task, cfg.env.task)
    if cfg.env.automaton == "authors":
        ldgba = authors_automaton(cfg.env.task, model.aps)
    else:
        ldgba = LDGBA.from_ltl(formula, aps=model.aps)
    return model, setting, ldgba


def make_env(cfg: DictConfig, model, ldgba: LDGBA, *, num_envs: int, max_steps: int, seed: int):
    """The product env of the config: world × automaton, observation window and history."""
    return make_product_env(
        model,
        ldgba,
        num_envs=num_envs,
        obs_window=cfg.env.obs_window,
        history=cfg.env.history,
        history_size=None if cfg.env.history is None else cfg.env.history_size,
        reward=cfg.env.reward,
        reward_mode=cfg.env.reward_mode,
        epsilon=cfg.env.epsilon,
        epsilon_prob=cfg.env.epsilon_prob,
        max_steps=max_steps,
        seed=seed,
        device=cfg.device,
    )


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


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

    # World, task and episode settings; null values take the paper's (model.metadata["paper"]).
    model, setting, ldgba = build_world_and_task(cfg)
    max_steps = cfg.env.max_steps or setting.max_steps
    gamma = cfg.loss.gamma or setting.gamma
    total_frames = cfg.collector.total_frames or setting.episodes * max_steps
    eval_steps = cfg.eval.steps or max_steps

    # Envs: one for the collector (with the episode return for the training curve), one for evaluation.
    # Each keeps its own window / history state, so they are never shared.
    train_env = make_env(cfg, model, ldgba, num_envs=cfg.env.num_envs, max_steps=max_steps, seed=cfg.seed)
    train_env.append_transform(RewardSum(in_keys=["reward"], out_keys=["episode_reward"]))
    eval_env = make_env(cfg, model, ldgba, num_envs=min(cfg.eval.num_envs, cfg.eval.episodes),
                        max_steps=max_steps, seed=cfg.eval.seed)  # fmt: skip

    # Exact optimum of the fully observable product (same reward, discount and episode length).
    oracle_return = None
    if cfg.eval.oracle:
        with torch_threads(1):  # value iteration is thousands of tiny ops: extra threads only slow it down
            oracle = Oracle(model, ldgba, gamma=gamma, reward=cfg.env.reward, reward_mode=cfg.env.reward_mode)
            oracle_return = oracle.expected(eval_steps)["return_mean"]

    # Q-network wired to the env's specs, greedy actor + mask-aware ε-greedy exploration.
    actor = make_q_actor(cfg.network.kind, train_env, **OmegaConf.to_container(cfg.network[cfg.network.kind]))
    egreedy = make_egreedy_module(actor, eps_init=cfg.exploration.eps_init, eps_end=cfg.exploration.eps_end)
    explore = TensorDictSequential(actor, egreedy)
    schedule = EpsilonSchedule(
        cfg.exploration.schedule,
        eps_init=cfg.exploration.eps_init,
        eps_end=cfg.exploration.eps_end,
        annealing_frames=cfg.exploration.annealing_frames,
        total_episodes=max(1, total_frames // max_steps),
        decay_rate=cfg.exploration.decay_rate,
    )

    # Replay buffer of the keys the loss reads (observations and masks at t and t + 1), n-step optional.
    obs_keys = [*actor.in_keys, "action_mask"]
    stored_keys = [*obs_keys, "action", *[("next", k) for k in obs_keys]]
    stored_keys += [("next", k) for k in ("reward", "done", "terminated", "truncated")]
    multi_step = cfg.loss.n_steps > 1
    buffer = TensorDictReplayBuffer(
        # n-step returns need the env rows kept apart in time: a [num_envs, T] storage.
        storage=LazyTensorStorage(cfg.buffer.size, ndim=2 if multi_step else 1, device=cfg.device),
        batch_size=cfg.buffer.batch_size,
        transform=MultiStepTransform(cfg.loss.n_steps, gamma) if multi_step else None,
    )

    # DQN loss with a delayed target network, its updater and the optimiser.
    loss_module = DQNLoss(actor, loss_function=cfg.loss.loss_function, delay_value=True, double_dqn=cfg.loss.double_dqn)
    loss_module.make_value_estimator(gamma=gamma)
    if cfg.loss.target_update == "hard":
        target_updater = HardUpdate(loss_module, value_network_update_interval=cfg.loss.hard_update_interval)
    else:
        target_updater = SoftUpdate(loss_module, tau=cfg.loss.tau)
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=cfg.optim.lr)

    # Counters and histories: restored from the checkpoint when resuming.
    progress = {"frames": 0, "episodes": 0, "updates": 0, "seconds": 0.0, "eval_seconds": 0.0}
    evaluations: list[dict] = []
    episode_returns: list[float] = []
    logger_state = None
    if cfg.resume:
        state = load_checkpoint(checkpoint_dir, buffer if cfg.checkpoint.replay_buffer else None)
        loss_module.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        if isinstance(target_updater, HardUpdate):
            target_updater.counter = state["target_counter"]
        progress, evaluations, episode_returns = state["progress"], state["evaluations"], state["episode_returns"]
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

    def checkpoint() -> None:
        save_checkpoint(
            checkpoint_dir,
            {
                "progress": dict(progress, seconds=elapsed()),
                "evaluations": evaluations,
                "episode_returns": episode_returns,
                "loss": loss_module.state_dict(),
                "optimizer": optimizer.state_dict(),
                "target_counter": getattr(target_updater, "counter", 0),
                "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()},
                "logger": None if logger is None else logger.state_dict(),
                "config": config,
            },
            buffer if cfg.checkpoint.replay_buffer else None,
        )

    seconds_before = progress["seconds"]

    def elapsed() -> float:
        """Wall seconds of this run so far, setup and evaluations included, across resumes."""
        return seconds_before + time.perf_counter() - wall_start

    def run_evaluation(episodes: int) -> dict:
        start = time.perf_counter()
        out = evaluate(eval_env, actor, episodes=episodes, steps=eval_steps, seed=cfg.eval.seed, oracle=oracle_return)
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
    window_losses, window_returns = [], []
    stopped_early = False
    bar = tqdm(total=total_frames, initial=progress["frames"], unit="frame", disable=not cfg.logger.progress,
               dynamic_ncols=True, desc=cfg.name)  # fmt: skip
    eps = schedule.apply(egreedy, progress["frames"], progress["episodes"])
    batches = collector if progress["frames"] < total_frames else []  # a finished run resumed: nothing to collect
    for batch in batches:
        progress["frames"] += batch.numel()
        # Episodes that ended in this batch, in the order they ended (batch is [num_envs, T]).
        done = batch["next", "done"].squeeze(-1).T
        finished = batch["next", "episode_reward"].squeeze(-1).T[done].tolist()
        episode_returns += finished
        window_returns += finished
        progress["episodes"] += len(finished)
        # One-step data is stored flat; n-step returns need each env's row in time order: [num_envs, T].
        buffer.extend(batch.select(*stored_keys) if multi_step else batch.select(*stored_keys).reshape(-1))
        eps = schedule.apply(egreedy, progress["frames"], progress["episodes"])

        if len(buffer) >= max(cfg.buffer.learning_starts, cfg.buffer.batch_size):
            for _ in range(cfg.optim.updates_per_batch):
                loss = loss_module(buffer.sample())["loss"]
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.optim.max_grad_norm is not None:
                    torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.optim.max_grad_norm)
                optimizer.step()
                target_updater.step()
                window_losses.append(loss.detach())
            progress["updates"] += cfg.optim.updates_per_batch

        if progress["frames"] >= next_log:
            metrics = {"train/epsilon": eps, "train/episodes": progress["episodes"],
                       "train/updates": progress["updates"], "time/seconds": elapsed()}  # fmt: skip
            if window_losses:
                metrics["train/loss"] = float(torch.stack(window_losses).mean())
            if window_returns:
                metrics["train/episode_reward"] = float(np.mean(window_returns))
            if logger is not None:
                logger.log_metrics(metrics, step=progress["frames"])
            window_losses, window_returns = [], []
            next_log = progress["frames"] + cfg.logger.interval_frames

        if progress["frames"] >= next_eval or progress["frames"] >= total_frames:
            evaluations.append(run_evaluation(cfg.eval.episodes))
            next_eval = (progress["frames"] // cfg.eval.interval_frames + 1) * cfg.eval.interval_frames
            if logger is not None:
                logger.log_metrics({f"eval/{k}": v for k, v in evaluations[-1].items() if k != "frames"},
                                   step=progress["frames"])  # fmt: skip
            ratio = evaluations[-1].get("ratio_to_oracle")
            tqdm.write(_summary(evaluations[-1]))
            stopped_early = cfg.eval.stop_ratio is not None and ratio is not None and ratio >= cfg.eval.stop_ratio

        if next_ckpt is not None and progress["frames"] >= next_ckpt:
            checkpoint()
            next_ckpt = (progress["frames"] // ckpt_every + 1) * ckpt_every

        last = evaluations[-1] if evaluations else {}
        recent = episode_returns[-10:]
        bar.update(batch.numel())
        bar.set_postfix(reward=f"{np.mean(recent):.1f}" if recent else "-", eps=f"{eps:.3f}",
                        ratio=f"{last['ratio_to_oracle']:.3f}" if "ratio_to_oracle" in last else "-")  # fmt: skip
        if progress["frames"] >= total_frames or stopped_early:
            break
    bar.close()
    collector.shutdown()
    train_seconds = elapsed()
    if ckpt_every is not None:
        checkpoint()

    # ------------------------------------------------------------------------------------------ outputs
    final = run_evaluation(cfg.eval.final_episodes) if cfg.eval.final_episodes else None
    torch.save({"actor": actor.state_dict(), "config": config}, run_dir / "model.pt")
    metrics = {
        "name": cfg.name,
        "seed": cfg.seed,
        "config": config,
        "oracle_return": oracle_return,
        "paper_result": cfg.paper_result,
        "frames": progress["frames"],
        "episodes": progress["episodes"],
        "updates": progress["updates"],
        "train_seconds": train_seconds,
        "eval_seconds": progress["eval_seconds"],
        "stopped_early": stopped_early,
        "final": final,
        "evaluations": evaluations,
        "train_paper_score": _finite_or_none(paper_score(episode_returns, block=setting.curve_block)),
        "episode_returns": [round(r, 2) for r in episode_returns],
    }
    if cfg.outputs.figures:
        curve = plot_reward_curves({cfg.name: episode_returns}, oracle=oracle_return,
                                   paper=None if cfg.paper_result is None else {cfg.name: cfg.paper_result},
                                   title=f"{cfg.name}, seed {cfg.seed}: training episodes (ε-greedy)")  # fmt: skip
        curve.savefig(run_dir / "reward_curve.png", dpi=120)
        log_figure(logger, "figures/reward_curve", curve, step=progress["frames"])
    if cfg.outputs.figures and "grid" in model.metadata:  # the office's path: recipes/bullet_office.py
        # The path figure starts where the paper's verification runs start, when it says.
        path_model, _, path_ldgba = build_world_and_task(cfg, start=setting.eval_start)
        path_env = make_env(cfg, path_model, path_ldgba, num_envs=1, max_steps=max_steps, seed=cfg.eval.seed)
        path = record_path(path_env, actor, steps=cfg.outputs.path_steps or max_steps, seed=cfg.eval.seed)
        title = f"{cfg.name}: greedy path, reward {path.reward:,.0f}"
        figure = plot_grid_path(model.metadata["grid"], path, title=title)
        figure.savefig(run_dir / "path.png", dpi=120)
        log_figure(logger, "figures/path", figure, step=progress["frames"])
    if logger is not None:
        if final is not None:
            logger.log_metrics({f"final/{k}": v for k, v in final.items() if k != "frames"}, step=progress["frames"])
        name = f"{cfg.name}-seed{cfg.seed}-model"
        log_model(logger, run_dir / "model.pt", name, metadata={"frames": progress["frames"]})
        logger.shutdown()
    with open(run_dir / "metrics.json", "w") as f:
        json.dump(metrics, f, indent=1)
    return metrics


def _summary(evaluation: dict) -> str:
    ratio = evaluation.get("ratio_to_oracle")
    return (f"eval frames={evaluation['frames']} seconds={evaluation['seconds']:.0f} "
            f"return={evaluation['return_mean']:.1f} ratio={'-' if ratio is None else f'{ratio:.3f}'} "
            f"trap={evaluation['trap_rate']:.3f}")  # fmt: skip


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


@hydra.main(config_path="config", config_name="task2_static_q", version_base="1.3")
def main(cfg: DictConfig) -> None:
    metrics = train(cfg)
    final = metrics["final"] or (metrics["evaluations"] or [{}])[-1]
    summary = {k: final.get(k) for k in ("return_mean", "ratio_to_oracle", "accepting_mean", "trap_rate")}
    print(json.dumps({"name": metrics["name"], "seed": metrics["seed"], "frames": metrics["frames"],
                      "train_seconds": round(metrics["train_seconds"], 1), **summary}))  # fmt: skip


if __name__ == "__main__":
    main()
