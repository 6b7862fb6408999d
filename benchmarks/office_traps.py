"""Why a policy walks into the rejecting sink: each step into it, seen from the agent's exact belief.

Usage:
    python benchmarks/office_traps.py --runs results/office/office_task1_1dir/seed0 [more run folders]
        [--episodes 256] [--out results/office_traps.json]

Rolls out the run's greedy learned policy (``model.pt``), the QMDP belief policy (the agent's information,
exact belief) and the fully observable oracle on the same ``--episodes`` episodes of the run's length and
seed, and follows each with the exact belief of an agent that has the learner's information (observations,
its moves, the automaton state; ``BeliefFilter``, updated with the moves actually taken). For every move:
its true risk, the probability that it enters the sink from the true state, and its believed risk, the same
averaged over the belief. Per policy:

- *trap rate*: episodes that end in the sink; split by the move that entered it: *commanded* (its true risk
  ≥ 0.5: the commanded direction leads into the sink) or *slip* (the motion noise took it there);
- *exposure*: per episode, the moves with a positive true risk and their summed risk (the expected number of
  sink entries the moves asked for);
- at the entering moves: the belief's mass on the true state, the believed risk, and the cells they left; at the
  commanded ones, the cell the belief found most likely and the move the QMDP belief policy would have made.

A learned policy whose entries are commanded moves with a low believed risk acts against what it could know
(a learning failure); commanded moves with a high believed risk, or slips, come from where it walks.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from torchrl_ltl.evaluation import BeliefFilter, BeliefPolicy, BeliefValue, Oracle, qmdp_bound
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import DQNConfig, load_config, make_task_env, task_world, torch_threads


def rollout(env, policy, *, steps: int, seed: int):
    """``[N, T]`` greedy steps, seeded and stepped as ``evaluate`` does (so the same episodes); a row that is
    done is stepped on without a reset, and callers read its steps up to the first done."""
    out = []
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        td = env.reset()
        for _ in range(steps):
            td = env.step(policy(td))
            out.append(td.exclude("belief"))
            td = step_mdp(td)
    return torch.stack(out, dim=1)


def window_belief(belief: BeliefFilter, data, rows, steps, z, z_next, window: int) -> torch.Tensor:
    """``[E, S]``: the belief at ``(rows, steps)`` from the last ``window`` percepts and moves only, from a uniform
    prior over the states (what a window of that length can know); the exact belief where the episode is shorter."""
    start = (steps - window).clamp(min=0)
    b = torch.full((len(rows), belief.num_states), 1.0 / belief.num_states, dtype=torch.float64)
    at_reset = start == 0
    if at_reset.any():
        b[at_reset] = belief.reset(data["observation_index"][rows[at_reset], 0], z[rows[at_reset], 0])
    for k in range(window):
        t = start + k
        go = t < steps
        r, t = rows[go], t[go]
        b[go], _ = belief.update(b[go], z[r, t], data["action"][r, t], data["next", "observation_index"][r, t],
                                 z_next[r, t])  # fmt: skip
    return b


def diagnose(data, belief: BeliefFilter, window: int, value: BeliefValue | None = None) -> dict:
    """Trap entries and exposure of one ``rollout``, each move seen from the agent's exact belief and from the
    belief of its last ``window`` percepts and moves; with ``value``, what its greedy belief policy would have
    commanded at the commanded entries."""
    z_all = torch.arange(belief.num_z)
    sink_z = z_all[z_all // belief.tables.num_visited == belief.ldgba.sink]
    state_names = list(belief.model.state_names)
    z = belief.tables.z_of(data["q"], data.get("visited", None))  # [N, T]
    z_next = belief.tables.z_of(data["next", "q"], data.get(("next", "visited"), None))
    state, action, obs_next = data["state"], data["action"], data["next", "observation_index"]
    done = data["next", "done"].squeeze(-1)
    active = (done.long().cumsum(1) - done.long()) == 0  # up to and including each row's first done
    # risk[s, z, a]: P(the move enters the sink | s, z, a) = sum_s' T(s, a, s') P(z' in sink | z, s').
    into_sink = belief.z_step[:, :, sink_z].sum(-1)  # [Z, S']
    risk = torch.einsum("sat,zt->sza", belief.transitions, into_sink)
    N, T = state.shape
    b = belief.reset(data["observation_index"][:, 0], z[:, 0])
    beliefs = torch.zeros(N, T, belief.num_states, dtype=torch.float64)  # before each move
    for t in range(T):  # one Bayes step per move, vectorised over the episodes
        beliefs[:, t] = b
        if t + 1 < T:  # a row that ended restarts with a fresh reset: only its active steps are followed
            go = active[:, t + 1]
            b[go], _ = belief.update(b[go], z[go, t], action[go, t], obs_next[go, t], z_next[go, t])
    true_risk = risk[state, z, action]  # [N, T]
    believed_risk = (beliefs * risk.permute(1, 2, 0)[z, action]).sum(-1)
    mass = beliefs.gather(-1, state[..., None]).squeeze(-1)
    entered = (torch.isin(z_next, sink_z) & active).nonzero(as_tuple=True)  # (row, step) of each entry
    commanded = true_risk[entered] >= 0.5
    # The same entries seen from a belief that knows only the window's percepts (the window network's input).
    b_window = window_belief(belief, data, *entered, z, z_next, window)
    window_risk = (b_window * risk[:, z[entered], action[entered]].T).sum(-1)
    window_mass = b_window[torch.arange(len(b_window)), state[entered]]
    exposed = (true_risk > 0) & active
    at = tuple(e[commanded] for e in entered)
    hedge = {}
    if value is not None and len(at[0]):
        _, instead = value.evaluate(beliefs[at], z[at])
        hedge = dict(Counter(belief.model.action_names[int(a)] for a in instead).most_common())
    return {
        "episodes": N,
        "trap_rate": len(entered[0]) / N,
        "commanded": int(commanded.sum()),
        "slips": int((~commanded).sum()),
        "exposed_moves_per_episode": float(exposed.sum() / N),
        "expected_entries_per_episode": float((true_risk * active).sum() / N),
        "moves_per_episode": float(active.sum() / N),
        "entry_true_state_mass": float(mass[entered].mean()) if len(entered[0]) else None,
        "entry_believed_risk": float(believed_risk[entered].mean()) if len(entered[0]) else None,
        "commanded_believed_risk": float(believed_risk[entered][commanded].mean()) if commanded.any() else None,
        "commanded_foreseeable": int((believed_risk[entered][commanded] >= 0.02).sum()),
        "entry_window_true_state_mass": float(window_mass.mean()) if len(entered[0]) else None,
        "commanded_window_believed_risk": float(window_risk[commanded].mean()) if commanded.any() else None,
        "commanded_believed_cells": dict(Counter(state_names[int(c)] for c in beliefs[at].argmax(-1)).most_common()),
        "commanded_belief_policy_actions": hedge,
        "entry_cells": dict(Counter(state_names[int(s)] for s in state[entered]).most_common()),
        "mean_true_state_mass": float(mass[active].mean()),
    }


def diagnose_run(run: Path, episodes: int) -> dict[str, dict]:
    """The run's learned policy, the QMDP belief policy and the oracle on the run's evaluation episodes."""
    metrics = json.loads((run / "metrics.json").read_text())
    cfg = load_config(metrics["config"], DQNConfig)
    model, setting, ldgba = task_world(cfg.env)
    steps = cfg.env.max_steps or setting.max_steps
    reward, mode = cfg.env.reward, str(cfg.env.reward_mode)
    with torch_threads(1):
        oracle = Oracle(model, ldgba, gamma=setting.gamma, reward=reward, reward_mode=mode)
    belief = BeliefFilter(model, ldgba, reward=reward, reward_mode=mode)
    env = make_task_env(cfg.env, model, ldgba, num_envs=episodes, max_steps=steps, seed=cfg.eval.seed,
                        memory=cfg.network.memory())  # fmt: skip
    actor = make_q_actor(str(cfg.network.kind), env, **cfg.network.sizes())
    actor.load_state_dict(torch.load(run / "model.pt", weights_only=False)["actor"])
    qmdp = qmdp_bound(belief, setting.gamma, oracle=oracle)
    policies = {
        "learned": actor,
        "qmdp belief policy": BeliefPolicy(belief, qmdp),
        "oracle (sees the state)": oracle.policy(),
    }
    return {name: diagnose(rollout(env, policy, steps=steps, seed=cfg.eval.seed), belief, cfg.env.obs_window, qmdp)
            for name, policy in policies.items()}  # fmt: skip


def _top(counts: dict[str, int], most: int = 2) -> str:
    return ", ".join(f"{k} {v}" for k, v in list(counts.items())[:most]) or "-"


def _f(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True, help="finished recipes/dqn.py run folders")
    parser.add_argument("--episodes", type=int, default=256)
    parser.add_argument("--out", type=Path, default=None, help="JSON of the figures (default: print only)")
    args = parser.parse_args()
    missing = [
        str(run) for run in args.runs if not (run / "model.pt").is_file() or not (run / "metrics.json").is_file()
    ]
    if missing:
        parser.error(f"no model.pt and metrics.json in {', '.join(missing)}: pass folders of finished runs.")
    torch.set_num_threads(1)
    out = {}
    print(
        "| run | policy | trap rate | entries: commanded (foreseeable) / slips | exposed moves (expected entries) "
        "per episode | belief on the true cell: all moves / at entry / window's at entry | believed risk of the "
        "commanded entries: exact / window's | cells left | commanded entries: the belief's likeliest cell / the "
        "belief policy's move there |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for run in args.runs:
        out[str(run)] = results = diagnose_run(run, args.episodes)
        for name, r in results.items():
            cells = ", ".join(f"{k} {v}" for k, v in r["entry_cells"].items())
            print(f"| {run} | {name} | {r['trap_rate']:.3f} | {r['commanded']} ({r['commanded_foreseeable']}) / "
                  f"{r['slips']} | {r['exposed_moves_per_episode']:.1f} ({r['expected_entries_per_episode']:.3f}) | "
                  f"{r['mean_true_state_mass']:.2f} / {_f(r['entry_true_state_mass'])} / "
                  f"{_f(r['entry_window_true_state_mass'])} | {_f(r['commanded_believed_risk'])} / "
                  f"{_f(r['commanded_window_believed_risk'])} | {cells} | {_top(r['commanded_believed_cells'])} / "
                  f"{_top(r['commanded_belief_policy_actions'])} |", flush=True)  # fmt: skip
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"episodes": args.episodes, "runs": out}, indent=2))


if __name__ == "__main__":
    main()
