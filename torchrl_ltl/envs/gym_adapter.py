"""A gymnasium.Env for one (unbatched) PL-POMDP, and the ``torchrl_ltl/...`` registrations of the paper's worlds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from ..errors import ConfigError
from ._gym_render import state_image
from ._sampling import WorldSampler
from .paper import PAPER_GRIDWORLDS, paper_gridworld
from .plpomdp import PLPOMDP

__all__ = ["GYM_IDS", "PLPOMDPGymEnv", "make_paper_gym_env", "register_gym_envs"]

#: Registered gymnasium ids -> (paper_gridworld name, extra keyword arguments).
GYM_IDS: Mapping[str, tuple[str, dict[str, Any]]] = {
    # The plain go-to-goal POMDP of the paper's Section 2: reward 10 on every step spent in b.
    "torchrl_ltl/GridGoal-v0": ("goal", {"rewards": {"b": 10.0}}),
    "torchrl_ltl/GridTask-v0": ("task", {}),
    "torchrl_ltl/GridTaskDynamic-v0": ("task_dynamic", {}),
}


class PLPOMDPGymEnv(gymnasium.Env):
    """One copy of a PL-POMDP as a ``gymnasium.Env``, for users outside TorchRL.

    Observations are the feature vectors (``Box`` of shape ``[F]``, float32), actions ``Discrete(A)``.
    The reward is the model's own ``R(s, a, s')`` (0 if it has none: an LTL task's reward comes from the
    product with its automaton, which this adapter does not build). ``info`` carries ``"label"`` (bitmask
    over :attr:`aps`), ``"label_names"``, ``"observation_index"`` and ``"state"`` (privileged). The episode
    never terminates; it is truncated after ``max_steps`` steps if given (registered ids use gymnasium's
    ``TimeLimit`` with the paper's episode length instead). Randomness comes from ``self.np_random``,
    so ``reset(seed=...)`` reproduces episodes.

    Args:
        model: the world.
        max_steps: truncate after this many steps; ``None`` for never.
        render_mode: as gymnasium expects: ``None``; ``"ansi"`` (``render()`` returns the grid map with the
            agent as ``@`` for grid worlds, the state name otherwise); ``"rgb_array"`` (``render()``
            returns a ``uint8 [H, W, 3]`` picture: each state a square in the colour of its likeliest label,
            walls dark grey, the agent a dark dot; what ``RecordVideo`` and Stable-Baselines3's
            ``make_vec_env`` ask for); ``"human"`` (the ``"ansi"`` text printed at every reset and step).

    Examples:
        >>> import gymnasium
        >>> env = gymnasium.make("torchrl_ltl:torchrl_ltl/GridTask-v0")  # "module:id": no import needed
        >>> observation, info = env.reset(seed=0)
        >>> observation.shape, sorted(info)
        ((20,), ['label', 'label_names', 'observation_index', 'state'])
        >>> observation, reward, terminated, truncated, info = env.step(3)
        >>> reward, terminated, truncated
        (0.0, False, False)
    """

    metadata = {"render_modes": ["human", "ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, model: PLPOMDP, max_steps: int | None = None, render_mode: str | None = None) -> None:
        if not isinstance(model, PLPOMDP):
            raise ConfigError(f"model must be a PLPOMDP, got {type(model).__name__}.")
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
            raise ConfigError(f"max_steps must be a positive int or None, got {max_steps!r}.")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']} or None; pass e.g. "
                "render_mode='rgb_array' to gymnasium.make."
            )
        self.model = model
        self.max_steps = max_steps
        self.render_mode = render_mode
        self._sampler = WorldSampler(model, "cpu")
        features = model.features
        self._features = features.numpy()
        self.observation_space = spaces.Box(
            low=features.min(0).values.numpy(), high=features.max(0).values.numpy(), dtype=np.float32
        )
        self.action_space = spaces.Discrete(model.num_actions)
        self._state = self._observation = self._label = None
        self._steps = 0

    @property
    def aps(self) -> tuple[str, ...]:
        """Atomic proposition names; bit ``i`` of ``info["label"]`` is ``aps[i]``."""
        return self.model.aps

    def _uniform(self) -> torch.Tensor:
        return torch.from_numpy(self.np_random.random(3, dtype=np.float32)).unsqueeze(-1)

    def _emit(self) -> tuple[np.ndarray, dict[str, Any]]:
        label = int(self._label)
        info = {
            "label": label,
            "label_names": self.model.label_names(label),
            "observation_index": int(self._observation),
            "state": int(self._state),
        }
        return self._features[int(self._observation)].copy(), info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ConfigError(f"reset options {sorted(options)} are not supported; this env takes none.")
        self._state, self._observation, self._label = self._sampler.reset(self._uniform())
        self._steps = 0
        if self.render_mode == "human":
            self.render()
        return self._emit()

    def step(self, action: Any):
        if self._state is None:
            raise gymnasium.error.ResetNeeded("call reset() before step().")
        if not self.action_space.contains(action):
            raise ConfigError(
                f"action {action!r} is out of range: this world has {self.model.num_actions} actions "
                f"{list(self.model.action_names)}, ids 0..{self.model.num_actions - 1}."
            )
        action = torch.tensor([int(action)])
        self._state, self._observation, self._label, reward = self._sampler.step(self._state, action, self._uniform())
        self._steps += 1
        truncated = self.max_steps is not None and self._steps >= self.max_steps
        observation, info = self._emit()
        if self.render_mode == "human":
            self.render()
        return observation, 0.0 if reward is None else float(reward), False, truncated, info

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode; pass render_mode='ansi' or 'rgb_array'.")
            return None
        state = None if self._state is None else int(self._state)
        if self.render_mode == "rgb_array":
            return state_image(self.model, state)
        grid = self.model.metadata.get("grid")
        if grid is not None:
            text = grid.render(state)
        else:
            text = "(not reset)" if state is None else f"state {state} {self.model.state_names[state]}"
        if self.render_mode == "human":
            print(text, end="\n\n")
            return None
        return text


def make_paper_gym_env(
    name: str,
    *,
    dynamic: str | None = None,
    start: str | tuple[int, int] | Sequence[tuple[int, int]] | None = None,
    rewards: Mapping[str, float] | None = None,
    render_mode: str | None = None,
) -> PLPOMDPGymEnv:
    """The registered entry point: :class:`PLPOMDPGymEnv` of :func:`~torchrl_ltl.envs.paper_gridworld`."""
    return PLPOMDPGymEnv(paper_gridworld(name, dynamic=dynamic, start=start, rewards=rewards), render_mode=render_mode)


def register_gym_envs() -> None:
    """Registers :data:`GYM_IDS` with gymnasium (idempotent), with the paper's episode lengths as time limits."""
    for env_id, (name, kwargs) in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"{__name__}:make_paper_gym_env",
                max_episode_steps=PAPER_GRIDWORLDS[name].max_steps,
                kwargs={"name": name, **kwargs},
            )


register_gym_envs()
