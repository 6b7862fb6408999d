"""n-step samples: the target of a window that reaches a termination is terminal (NStepTermination)."""

from __future__ import annotations

import pytest

from torchrl_ltl.training import ReplayConfig, make_replay_buffer

KEYS = ["state", "action", *[("next", k) for k in ("state", "reward", "done", "terminated", "truncated")]]


@pytest.mark.parametrize("n_steps", [2, 5])
def test_windows_that_reach_a_termination_are_terminated(n_steps, office_random_rollout):
    rollout = office_random_rollout  # [env, time]
    buffer, store = make_replay_buffer(ReplayConfig(size=8192, batch_size=64), keys=KEYS, n_steps=n_steps, gamma=0.9)
    buffer.extend(store(rollout.clone()))
    stored = buffer[:]  # [env, time - n + 1] with the sample-time transforms applied
    terminated, done = rollout["next", "terminated"].squeeze(-1), rollout["next", "done"].squeeze(-1)
    checked = ended = 0
    for env_row in range(rollout.shape[0]):
        for t in range(stored.shape[1]):
            sample = stored[env_row, t]
            k = int(sample["steps_to_next_obs"])
            window = slice(t, t + k)
            # The window stops at the episode's end (done), and its target is the last transition's next state.
            assert not done[env_row, t : t + k - 1].any()
            assert int(sample["next", "state"]) == int(rollout["next", "state"][env_row, t + k - 1])
            expected = bool(terminated[env_row, window].any())
            assert bool(sample["next", "terminated"]) == expected and bool(sample["next", "done"]) >= expected
            checked, ended = checked + 1, ended + expected
    assert checked > 1000 and ended > 50
    # Without the fix, only the transition into the sink itself would be terminated: some are k > 1 steps before it.
    samples = buffer.sample(4096)
    steps, ended_samples = samples["steps_to_next_obs"].reshape(-1), samples["next", "terminated"].reshape(-1)
    assert bool((steps[ended_samples] > 1).any())
