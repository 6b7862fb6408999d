"""Auto-resets of the ending rows only (RowResetEnv, PLPOMDPEnv.maybe_reset): other rows bit-identical, reset
rows freshly started, and the same data as TorchRL's full-batch reset and merge, alone, batched and collected."""

from __future__ import annotations

from functools import partial

import pytest
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import Compose, EnvBase, ParallelEnv, SerialEnv, StepCounter, TransformedEnv

from torchrl_ltl.automata import authors_automaton, product_tables
from torchrl_ltl.envs import (
    PLPOMDPEnv,
    RowResetEnv,
    WarehouseEnv,
    make_product_env,
    make_warehouse_env,
    paper_gridworld,
    resets_rows,
)
from torchrl_ltl.transforms import (
    PAD_ID,
    AutomatonHistory,
    LabelHistory,
    LDGBAProduct,
    ObservationWindow,
    PreviousAction,
)

WINDOW, HISTORY, MAX_STEPS = 4, 3, 7
# task1 has ε-jumps (held rows); "+moves": the window also holds the last world move (PreviousAction)
CASES = [("task2", "q"), ("task1", "q"), ("task2", "label"), ("task1", "q+moves")]


def _world(num_envs: int, seed: int) -> PLPOMDPEnv:
    return PLPOMDPEnv(paper_gridworld("task"), num_envs=num_envs, max_steps=MAX_STEPS, seed=seed)


def _transforms(task: str, history: str) -> Compose:
    history, moves = history.removesuffix("+moves"), history.endswith("+moves")
    memory = AutomatonHistory(HISTORY) if history == "q" else LabelHistory(HISTORY)
    before = [PreviousAction(4)] if moves else []
    window = ObservationWindow(WINDOW, in_key=before[0].out_key if moves else "observation")
    return Compose(LDGBAProduct(authors_automaton(task)), *before, window, memory)


def row_reset_env(task: str = "task2", history: str = "q", num_envs: int = 32, seed: int = 0) -> RowResetEnv:
    return make_product_env(
        paper_gridworld("task"),
        authors_automaton(task),
        num_envs=num_envs,
        obs_window=WINDOW,
        history=history.removesuffix("+moves"),
        history_size=HISTORY,
        previous_action=history.endswith("+moves"),
        max_steps=MAX_STEPS,
        seed=seed,
    )


def torchrl_reset_env(task: str = "task2", history: str = "q", num_envs: int = 32, seed: int = 0) -> TransformedEnv:
    """The same stack as a plain TransformedEnv: TorchRL's own reset and merge."""
    return TransformedEnv(_world(num_envs, seed), _transforms(task, history))


def _actions(env: EnvBase, steps: int, seed: int = 0) -> list[torch.Tensor]:
    n = int(env.full_action_spec["action"].space.n)
    g = torch.Generator().manual_seed(seed)
    return [torch.randint(n, env.batch_size, generator=g) for _ in range(steps)]


def _assert_same(a: TensorDictBase, b: TensorDictBase) -> None:
    assert sorted(map(str, a.keys(True, True))) == sorted(map(str, b.keys(True, True)))
    for key in a.keys(True, True):
        assert a.get(key).dtype == b.get(key).dtype, key
        assert torch.equal(a.get(key), b.get(key)), key


def _run(env: EnvBase, actions: list[torch.Tensor], maybe_reset=None) -> tuple[list, list, int]:
    """Transitions and roots of ``step_and_maybe_reset`` (``maybe_reset`` replaces the env's own), reset rows."""
    transitions, roots, resets = [], [], 0
    td = env.reset()
    for action in actions:
        td["action"] = action
        if maybe_reset is None:
            out, td = env.step_and_maybe_reset(td)
        else:
            out = env.step(td)
            td = maybe_reset(env, env._step_mdp(out))
        resets += int(out["next", "done"].sum())
        transitions.append(out.clone())
        roots.append(td.clone())
    return transitions, roots, resets


def _check_fresh(env: RowResetEnv, root: TensorDictBase, rows: torch.Tensor, history: str) -> None:
    """Rows ``rows`` of ``root`` hold a reset: window of the first observation, history [-1, .., -1, v0], q0."""
    product = env.transform[0]
    tables = product_tables(product.ldgba)
    history, moves = history.removesuffix("+moves"), history.endswith("+moves")
    obs = root["observation"][rows]
    if moves:  # the move part is zero at reset
        obs = torch.cat([obs, obs.new_zeros(len(obs), 4)], -1)
        assert torch.equal(root["observation_and_action"][rows], obs)
    assert torch.equal(root["observation_window"][rows], obs[:, None].expand(-1, WINDOW, -1))
    q0 = tables.initial[root["label"][rows]]
    assert torch.equal(root["q"][rows], q0)
    assert torch.equal(root["action_mask"][rows], product._t.mask[q0])
    value = q0 if history == "q" else root["label"][rows].masked_fill(root["label"][rows] == 0, PAD_ID)
    memory = root[f"{history}_history"][rows]
    assert memory[:, :-1].eq(PAD_ID).all() and torch.equal(memory[:, -1], value)
    for key in ("done", "terminated", "truncated", "accepting", "epsilon_step", "hold"):
        assert not root[key][rows].any(), key
    if not rows.all():  # TorchRL's merge zeroes the entries a reset does not write, unless every row resets
        assert root["action"][rows].eq(0).all()


@pytest.mark.parametrize("task,history", CASES)
def test_reset_rows_change_only_the_ending_rows(task, history):
    env = row_reset_env(task, history)
    td = env.reset()
    checked = 0
    for action in _actions(env, 40, seed=1):
        td["action"] = action
        out = env.step(td)
        final = out.clone()
        root = env._step_mdp(out)
        before = root.clone()
        done = root["done"].squeeze(-1)
        td = env.maybe_reset(root)
        for key in before.keys(True, True):  # rows that go on: bit-identical, every entry
            assert torch.equal(td[key][~done], before[key][~done]), key
        _assert_same(out, final)  # the transition keeps its final step (no write through shared tensors)
        if done.any():
            _check_fresh(env, td, done, history)
            checked += int(done.sum())
    assert checked > 10, "the run should end episodes by traps and time limits"


@pytest.mark.parametrize("task,history", CASES)
def test_reset_rows_are_torchrls_reset(task, history):
    """Same draws and the same data as TorchRL's full-batch reset and merge, step after step."""
    fast, slow = row_reset_env(task, history, seed=4), torchrl_reset_env(task, history, seed=4)
    actions = _actions(fast, 40, seed=2)
    fast_out, fast_roots, resets = _run(fast, actions)
    slow_out, slow_roots, slow_resets = _run(slow, actions)
    assert resets == slow_resets and resets > 10
    for a, b in zip(fast_out + fast_roots, slow_out + slow_roots, strict=True):
        _assert_same(a, b)


def test_reset_rows_match_torchrls_reset_on_the_bare_env():
    fast, slow = _world(32, 5), _world(32, 5)
    actions = _actions(fast, 30, seed=3)
    fast_out, fast_roots, resets = _run(fast, actions)
    slow_out, slow_roots, _ = _run(slow, actions, maybe_reset=EnvBase.maybe_reset)
    assert resets >= 32 * 3
    for a, b in zip(fast_out + fast_roots, slow_out + slow_roots, strict=True):
        _assert_same(a, b)


def test_partial_reset_draws_only_the_reset_rows():
    """``reset()`` with a ``"_reset"`` mask draws one uniform per draw of a reset row, in row order."""
    env = _world(6, 7)
    td = env.reset()
    state = env.get_extra_state()
    mask = torch.tensor([False, True, False, False, True, False])
    before = td.clone()
    td = env.reset(td.set("_reset", mask.unsqueeze(-1)))
    # Rows 1 and 4 took the generator's next two draws of each kind; the others kept theirs.
    generator = torch.Generator()
    generator.set_state(state["rng"])
    s0, o0, label0 = env._sampler.reset(torch.rand((3, 2), generator=generator))
    assert td["state"][mask].tolist() == s0.tolist() and td["label"][mask].tolist() == label0.tolist()
    assert td["observation_index"][mask].tolist() == o0.tolist()
    for key in ("state", "label", "observation_index", "observation"):
        assert torch.equal(td[key][~mask], before[key][~mask]), key
    assert torch.equal(env._rng.get_state(), generator.get_state())


@pytest.mark.parametrize(
    "batched", [SerialEnv, partial(ParallelEnv, mp_start_method="fork")], ids=["serial", "parallel"]
)
def test_batched_envs_reset_the_same_rows(batched):
    """Workers reset by TorchRL (SerialEnv) or row by row (ParallelEnv workers' step_and_maybe_reset) agree
    with single envs of the same seeds."""
    factories = [partial(row_reset_env, "task1", "q", 8, seed) for seed in (11, 12)]
    env = batched(2, factories)
    try:
        actions = _actions(env, 25, seed=6)
        outs, roots, resets = _run(env, actions)
    finally:
        env.close()
    assert resets > 5
    for worker, make in enumerate(factories):
        single = make()
        single_outs, single_roots, _ = _run(single, [a[worker] for a in actions])
        for a, b in zip(outs + roots, single_outs + single_roots, strict=True):
            b_keys = set(map(str, b.keys(True, True)))
            for key in a.keys(True, True):
                if str(key) in b_keys:
                    assert torch.equal(a[worker][key], b[key]), (worker, key)


def test_collector_batches_are_torchrls():
    """A Collector over the row-reset stack gathers what it gathers over TorchRL's reset (same policy draws)."""
    batches = []
    for make in (row_reset_env, torchrl_reset_env):
        env = make("task1", "q", 16, seed=9)
        torch.manual_seed(0)
        collector = Collector(env, None, frames_per_batch=16 * 20, total_frames=16 * 40)
        batches.append([batch.clone() for batch in collector])
        collector.shutdown()
    for fast, slow in zip(*batches, strict=True):
        _assert_same(fast, slow)
    batch = batches[0][-1]
    done = batch["next", "done"].squeeze(-1)
    assert done.sum() > 5
    # After an end, the next step starts afresh; within an episode, next windows are the following roots.
    starts = torch.zeros_like(done)
    starts[:, 1:] = done[:, :-1]
    first = batch[starts]
    assert torch.equal(first["observation_window"], first["observation"][:, None].expand(-1, WINDOW, -1))
    assert first["q_history"][:, :-1].eq(PAD_ID).all() and not first["done"].any()
    goes_on = ~done[:, :-1]
    for key in ("observation_window", "q_history", "q", "state"):
        assert torch.equal(batch["next", key][:, :-1][goes_on], batch[key][:, 1:][goes_on]), key


def test_row_resets_need_row_local_transforms():
    class Opaque(ObservationWindow):
        """Declares no row resets, and checks it is reset on the whole batch (as one with per-env buffers)."""

        resets_rows = False

        def _reset(self, tensordict, tensordict_reset):
            assert tensordict_reset.batch_size == self.parent.batch_size
            return super()._reset(tensordict, tensordict_reset)

    assert resets_rows(_transforms("task2", "q"))
    assert not resets_rows(Compose(LDGBAProduct(authors_automaton("task2")), Opaque(WINDOW)))
    # Such a stack takes TorchRL's reset, with the same result.
    actions = _actions(row_reset_env(), 20, seed=8)
    env = RowResetEnv(_world(32, 0), Compose(LDGBAProduct(authors_automaton("task2")), Opaque(WINDOW)))
    reference = TransformedEnv(
        _world(32, 0), Compose(LDGBAProduct(authors_automaton("task2")), ObservationWindow(WINDOW))
    )
    for a, b in zip(*(_run(e, actions)[1] for e in (env, reference)), strict=True):
        _assert_same(a, b)
    # Appending one to a stack that already reset by rows switches it to TorchRL's reset too.
    env, reference = row_reset_env(seed=3), torchrl_reset_env(seed=3)
    _run(env, actions[:2]), _run(reference, actions[:2])
    env.append_transform(Opaque(2, out_key="short_window"))
    reference.append_transform(ObservationWindow(2, out_key="short_window"))
    for a, b in zip(*(_run(e, actions)[1] for e in (env, reference)), strict=True):
        _assert_same(a, b)


def test_transformed_base_env_takes_torchrls_reset():
    """A TransformedEnv as the base env: its own transforms reset too (it has no _reset_rows of its own)."""
    actions = _actions(row_reset_env(), 12, seed=9)

    def env(kind):
        inner = TransformedEnv(_world(32, 0), StepCounter(), auto_unwrap=False)
        return kind(inner, ObservationWindow(WINDOW), auto_unwrap=False)

    fast, slow = env(RowResetEnv), env(TransformedEnv)
    (_, fast_roots, resets), (_, slow_roots, _) = _run(fast, actions), _run(slow, actions)
    assert resets > 0
    for a, b in zip(fast_roots, slow_roots, strict=True):
        _assert_same(a, b)
    assert int(fast_roots[-1]["step_count"].max()) <= MAX_STEPS


def _warehouse_pair(seed: int) -> tuple[RowResetEnv, TransformedEnv]:
    fast = make_warehouse_env(16, max_steps=MAX_STEPS, seed=seed)
    slow = TransformedEnv(WarehouseEnv(16, max_steps=MAX_STEPS, seed=seed), fast.transform.clone())
    return fast, slow


def _agent_actions(steps: int, seed: int) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return [torch.randint(5, (16, 2), generator=g) for _ in range(steps)]


def _desynced_reset(env: EnvBase) -> TensorDictBase:
    """A reset, then a partial reset of every third row after 3 steps: the rows' clocks differ, so the time
    limit ends some rows and not others (the warehouse task has no sink)."""
    td = env.reset()
    for action in _agent_actions(3, seed=11):
        td["agents", "action"] = action
        td = env._step_mdp(env.step(td))
    return env.reset(td.set("_reset", (torch.arange(16) % 3 == 0).unsqueeze(-1)))


def test_warehouse_reset_rows_are_torchrls_reset():
    """The warehouse stack's row resets: the same draws and data as TorchRL's full-batch reset and merge."""
    fast, slow = _warehouse_pair(seed=5)
    assert isinstance(fast, RowResetEnv) and resets_rows(fast.transform)
    runs = []
    for env in (fast, slow):
        transitions, roots, resets = [], [], 0
        td = _desynced_reset(env)
        for action in _agent_actions(30, seed=7):
            td["agents", "action"] = action
            out, td = env.step_and_maybe_reset(td)
            resets += int(out["next", "done"].sum())
            transitions.append(out.clone())
            roots.append(td.clone())
        runs.append((transitions, roots, resets))
    assert runs[0][2] == runs[1][2] and runs[0][2] >= 16 * 3  # every row ends at least thrice (max_steps=7)
    for a, b in zip(runs[0][0] + runs[0][1], runs[1][0] + runs[1][1], strict=True):
        _assert_same(a, b)


def test_warehouse_reset_rows_change_only_the_ending_rows():
    fast, _ = _warehouse_pair(seed=6)
    td = _desynced_reset(fast)
    starts = torch.tensor(fast.base_env.world.starts)
    checked = partial = 0
    for action in _agent_actions(20, seed=8):
        td["agents", "action"] = action
        out = fast.step(td)
        final = out.clone()
        root = fast._step_mdp(out)
        before = root.clone()
        done = root["done"].squeeze(-1)
        td = fast.maybe_reset(root)
        for key in before.keys(True, True):
            assert torch.equal(td[key][~done], before[key][~done]), key
        _assert_same(out, final)
        if done.any():
            partial += bool((~done).any())
            assert torch.equal(td["agents", "state"][done], starts.expand(int(done.sum()), 2))
            window = td["agents", "observation_window"][done]
            assert torch.equal(window, td["agents", "observation"][done].unsqueeze(2).expand_as(window))
            assert not td["done"][done].any() and td["agents", "q_history"][done][..., :-1].eq(PAD_ID).all()
            checked += int(done.sum())
    assert checked >= 16 * 2 and partial >= 2


def test_warehouse_bare_env_resets_rows_as_torchrl():
    fast, slow = WarehouseEnv(16, max_steps=MAX_STEPS, seed=9), WarehouseEnv(16, max_steps=MAX_STEPS, seed=9)
    outs = []
    for env, maybe_reset in ((fast, None), (slow, EnvBase.maybe_reset)):
        td, seen = _desynced_reset(env), []
        for action in _agent_actions(20, seed=10):
            td["agents", "action"] = action
            if maybe_reset is None:
                out, td = env.step_and_maybe_reset(td)
            else:
                out = env.step(td)
                td = maybe_reset(env, env._step_mdp(out))
            seen += [out.clone(), td.clone()]
        outs.append(seen)
    for a, b in zip(*outs, strict=True):
        _assert_same(a, b)
