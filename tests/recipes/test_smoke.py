"""Every experiment config runs end to end on a few hundred frames."""

from __future__ import annotations

import json

import pytest
import torch

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import paper_gridworld
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import Oracle
from torchrl_ltl.training import load_best_policy

from .conftest import EXPERIMENTS


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_experiment_runs(recipe, make_cfg, experiment, tmp_path):
    cfg = make_cfg(experiment)
    metrics = recipe.train(cfg)
    # 2 batches of 128 frames, 2 updates each once the buffer holds 128 frames; n-step returns hold back the last
    # n - 1 steps of each env's row, so the quickstart's 5-step buffer reaches 128 only after the second batch.
    assert metrics["frames"] == 256 and metrics["updates"] == (2 * 2 if cfg.loss.n_steps == 1 else 2)
    assert [e["frames"] for e in metrics["evaluations"]] == [128, 256]
    final = metrics["final"]
    assert final["episodes"] == 4 and final["steps"] == 25
    assert 0.0 <= final["ratio_to_oracle"] and metrics["oracle_return"] > 0
    # Every grid product is small enough for the exact belief (the random ε-jumps of the paper's preset aside).
    if cfg.env.epsilon == "action":
        assert metrics["yardstick"]["episodes"] == 4 and final["ratio_to_yardstick"] >= 0.0
    else:
        assert "epsilon='random'" in metrics["yardstick"]["skipped"] and "ratio_to_yardstick" not in final
    on_disk = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert on_disk["final"] == final and on_disk["config"]["name"] == experiment
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)
    assert saved["config"]["network"]["kind"] == cfg.network.kind


def test_paper_preset(recipe, make_cfg):
    # The authors' settings on top of the experiment: one env, a batch of 32 every 32 steps, exponential ε.
    paper = make_cfg("task2_static_q", "preset=paper", smoke=False)
    assert (paper.env.num_envs, paper.collector.frames_per_batch, paper.buffer.batch_size) == (1, 32, 32)
    assert paper.exploration.schedule == "exponential" and paper.exploration.eps_end == 0.001
    assert paper.buffer.size == 1_000_000 and paper.collector.total_frames is None  # the paper's 15,000 episodes
    assert paper.optim.max_grad_norm is None and not paper.loss.double_dqn and paper.optim.updates_per_batch == 1
    assert paper.env.history == "q" and paper.env.automaton == "authors"  # the experiment's world and task stay
    assert make_cfg("task2_static_q").loss.gamma == 0.97 and paper.loss.gamma is None  # the learner's discount
    cfg = make_cfg("task2_static_q", "preset=paper", "env.num_envs=1", "collector.frames_per_batch=32",
                   "buffer.learning_starts=32", "optim.updates_per_batch=1", "collector.total_frames=128")  # fmt: skip
    metrics = recipe.train(cfg)
    assert metrics["frames"] == 128 and metrics["updates"] == 4


def test_variants_n_step_soft_update_figures(recipe, make_cfg, tmp_path):
    # n-step returns through MultiStepTransform, Polyak target updates, smooth L1, and both figures.
    # The n-step buffer holds back the last n steps of each env row: 8 x (16 - 3) frames after one batch.
    variants = ["loss.n_steps=3", "loss.target_update=soft", "loss.loss_function=smooth_l1", "outputs.figures=true"]
    cfg = make_cfg("task2_static_label", *variants, "exploration.schedule=exponential", "buffer.learning_starts=104")
    metrics = recipe.train(cfg)
    assert metrics["frames"] == 256 and metrics["updates"] == 2 * 2
    for figure in ("reward_curve.png", "path.png"):
        assert (tmp_path / "run" / figure).stat().st_size > 10_000


def test_evaluation_episodes_may_outlast_training_episodes(recipe, make_cfg):
    # Training on 20-move episodes, scored on 40-move ones against the oracle of 40 moves.
    metrics = recipe.train(make_cfg("task2_static_q_spot", "env.max_steps=20", "eval.steps=40"))
    assert metrics["final"]["steps"] == 40 and metrics["config"]["env"]["max_steps"] == 20
    model = paper_gridworld("task")
    oracle = Oracle(model, LDGBA.from_ltl(model.metadata["paper"].formula, aps=model.aps), gamma=0.99)
    assert metrics["oracle_return"] == pytest.approx(oracle.expected(40)["return_mean"])
    # 8 envs x 32 steps: every env ends a 20-move training episode (ε-jumps aside), none a 40-move one.
    assert 8 <= metrics["episodes"] <= 16


def test_learner_discount_is_not_the_task_discount(recipe, make_cfg, tmp_path):
    # loss.gamma is the learner's only: the oracle and the ratios keep the task's (env.gamma, else the paper's).
    model = paper_gridworld("task")
    ldgba = LDGBA.from_ltl(model.metadata["paper"].formula, aps=model.aps)
    oracle = {gamma: Oracle(model, ldgba, gamma=gamma).expected(40)["return_mean"] for gamma in (0.5, 0.99)}
    assert oracle[0.5] < oracle[0.99] - 0.01  # a myopic oracle scores less over the episode (exact values)
    learner_only = recipe.train(make_cfg("task2_static_q_spot", "loss.gamma=0.5", "eval.steps=40"))
    assert learner_only["config"]["loss"]["gamma"] == 0.5 and learner_only["config"]["env"]["gamma"] is None
    assert learner_only["oracle_return"] == pytest.approx(oracle[0.99])
    assert learner_only["discounts"] == {"task": 0.99, "learner": 0.5}  # both as resolved, beside the given config
    task = recipe.train(make_cfg("task2_static_q_spot", "env.gamma=0.5", "loss.gamma=null", "eval.steps=40",
                                 f"run_dir={tmp_path}/task"))  # fmt: skip
    assert task["config"]["env"]["gamma"] == 0.5 and task["oracle_return"] == pytest.approx(oracle[0.5])
    assert task["discounts"] == {"task": 0.5, "learner": 0.5}  # a null loss.gamma takes the task's


class _Weights(torch.nn.Module):
    """Receives the state dict that ``load_best_policy`` loads."""

    def load_state_dict(self, state, *args, **kwargs):
        self.weights = dict(state)


def test_final_report_is_the_best_policy_on_held_out_episodes(recipe, make_cfg, tmp_path):
    # Three evaluations choose the best policy; the final one scores it on other episodes (eval.final_seed).
    metrics = recipe.train(make_cfg("task2_static_label", "collector.total_frames=384", "eval.final_seed=7"))
    final, last, best = metrics["final"], metrics["final_last"], metrics["best"]
    assert len(metrics["evaluations"]) == 3
    assert best["ratio_to_oracle"] == max(e["ratio_to_oracle"] for e in metrics["evaluations"])
    assert final["policy_frames"] == best["frames"] and final["seed"] == 7 and final["episodes"] == 4
    if best["frames"] == 384:  # the last weights are the best: one final evaluation
        assert final["policy"] == "last" and last is None
    else:
        assert final["policy"] == "best" and (last["policy"], last["policy_frames"], last["seed"]) == ("last", 384, 7)
    # model.pt holds the reported policy: the weights in best_policy/.
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actor"]
    weights = _Weights()
    assert load_best_policy(tmp_path / "run", weights)["frames"] == best["frames"]
    assert saved.keys() == weights.weights.keys()
    assert all(torch.equal(saved[k], weights.weights[k]) for k in saved)


def test_final_seed_must_differ_from_the_evaluation_seed(recipe, make_cfg):
    with pytest.raises(ConfigError, match=r"eval\.final_seed=12345 equals eval\.seed"):
        recipe.train(make_cfg("task2_static_label", "eval.final_seed=12345"))


def test_shaping_changes_the_targets_not_the_reported_returns(recipe, make_cfg):
    cfg = make_cfg("office_task2_1dir", "loss.shaping=10", "env.max_steps=10")
    metrics = recipe.train(cfg)
    assert metrics["config"]["loss"]["shaping"] == 10.0
    assert metrics["updates"] == (2 * 2 if cfg.loss.n_steps == 1 else 2)  # n-step returns hold back n - 1 steps
    # Task 2 pays 10 per step of its final loop; shaped rewards (γΦ' - Φ, γ = 0.99) are not multiples of 10.
    returns = torch.tensor(metrics["episode_returns"])
    assert len(returns) >= 8 and torch.equal(returns % 10, torch.zeros_like(returns))


def test_window_of_observation_ids(recipe, make_cfg, tmp_path):
    """env.window_of=observation_index: the env and the replay buffer keep observation ids, the actor looks the
    features up; the run trains and evaluates as with the feature window."""
    cfg = make_cfg("task2_static_q", "env.window_of=observation_index")
    metrics = recipe.train(cfg)
    assert metrics["frames"] == 256 and metrics["updates"] == (2 * 2 if cfg.loss.n_steps == 1 else 2)
    assert metrics["config"]["env"]["window_of"] == "observation_index"
    assert 0.0 <= metrics["final"]["ratio_to_oracle"]
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actor"]
    assert not any("features" in key for key in saved)  # the table is the world's, not a weight


def test_recurrent_network(recipe, make_cfg, tmp_path):
    """network.kind=recurrent: the envs carry its memory, the buffer holds 16-step sequences (8 envs x 16 steps a
    batch), the learner burns in 4 of them, with TD(λ) targets; training, evaluation and outputs as for the other
    networks."""
    overrides = ["network.kind=recurrent", "network.recurrent.memory_hidden=16", "loss.burn_in=4", "loss.lmbda=0.8"]
    cfg = make_cfg("office_task1_1dir", *overrides)
    metrics = recipe.train(cfg)
    assert metrics["frames"] == 256 and metrics["updates"] == 2 * 2
    assert metrics["config"]["network"]["kind"] == "recurrent" and metrics["config"]["loss"]["burn_in"] == 4
    assert metrics["config"]["loss"]["lmbda"] == 0.8
    assert metrics["final"]["episodes"] == 4 and 0.0 <= metrics["final"]["ratio_to_oracle"]
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actor"]
    assert any(key.endswith("lstm.weight_hh_l0") and value.shape == (64, 16) for key, value in saved.items())


def test_sink_penalty_changes_the_targets_not_the_reported_returns(recipe, make_cfg):
    metrics = recipe.train(make_cfg("office_task1_4dir", "loss.sink_penalty=100", "env.max_steps=10"))
    assert metrics["updates"] == 2 * 2 and metrics["config"]["loss"]["sink_penalty"] == 100.0
    returns = torch.tensor(metrics["episode_returns"])  # the frontier pays 10s; the penalty is never reported
    assert len(returns) >= 8 and bool((returns >= 0).all()) and torch.equal(returns % 10, torch.zeros_like(returns))


def test_belief_qmdp_learns_from_the_privileged_state_and_acts_without_it(recipe, make_cfg, tmp_path):
    """network.kind=belief_qmdp: the buffer keeps the state and the next one (the targets of its Q*); the saved
    actor holds the belief and Q*, and acts on the window, the q history and q."""
    metrics = recipe.train(make_cfg("office_task1_1dir", "network.kind=belief_qmdp"))
    assert metrics["config"]["network"]["kind"] == "belief_qmdp" and metrics["updates"] == 2 * 2
    assert metrics["final"]["episodes"] == 4 and 0.0 <= metrics["final"]["ratio_to_oracle"]
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actor"]
    assert any("state_q.embedding" in key for key in saved) and any("belief.observation_lstm" in key for key in saved)


def test_state_prediction_trains_on_the_window_of_observation_ids(recipe, make_cfg):
    """loss.state_prediction: the replay buffer keeps the privileged state for the head, which reads the looked-up
    window's representation; the policy and every reported figure stay as they were."""
    cfg = make_cfg("task2_static_q", "env.window_of=observation_index", "loss.state_prediction=1")
    metrics = recipe.train(cfg)
    assert metrics["config"]["loss"]["state_prediction"] == 1.0
    assert metrics["updates"] == (2 * 2 if cfg.loss.n_steps == 1 else 2) and metrics["final"]["episodes"] == 4
