"""The base of the transforms whose state is one entry of the tensordict (window, histories, previous move)."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs import Transform

from ..errors import ConfigError
from ._checks import parent_env

__all__ = ["TensorDictStateTransform"]


class TensorDictStateTransform(Transform):
    """One ``in_key`` in, one ``out_key`` out, and ``out_key`` is the transform's whole state.

    ``out_key`` goes into the observation spec and the state spec (batched envs send it back to their workers;
    resets keep the rows they do not reset); each step reads the root's ``out_key`` and ``("next", in_key)``.
    Offline, a transition (root ``out_key`` and ``"next"``) gets its ``("next", out_key)`` and a first step (no
    root ``out_key``) starts one as a reset does. Subclasses write ``_add_spec``, ``_reset`` and ``_step``.
    """

    #: Its reset state is in the tensordict, row by row: ``RowResetEnv`` may reset the ending rows alone.
    resets_rows = True

    @property
    def in_key(self) -> NestedKey:
        return self.in_keys[0]

    @property
    def out_key(self) -> NestedKey:
        return self.out_keys[0]

    def _add_spec(self, composite: Composite, source: Composite) -> Composite:
        """Writes the spec of ``out_key`` into ``composite``, from the spec of ``in_key`` in ``source``."""
        raise NotImplementedError

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        return self._add_spec(observation_spec, observation_spec)

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        parent = parent_env(self, "to read the spec of its input")
        input_spec = input_spec.clone()
        self._add_spec(input_spec["full_state_spec"], parent.full_observation_spec)
        return input_spec

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Offline: ``("next", out_key)`` of a transition, or a first ``out_key`` (no root one) as at reset."""
        next_tensordict = tensordict.get("next", None)
        if self.out_key not in tensordict.keys(True, True):
            self._reset(tensordict.empty(), tensordict)
        elif next_tensordict is None:
            raise ConfigError(
                f"{type(self).__name__}: offline use needs a transition (root {self.out_key!r} and "
                f"('next', {self.in_key!r})) or a first step (no root {self.out_key!r}); the tensordict has "
                f"{self.out_key!r} but no 'next' entry."
            )
        if next_tensordict is not None:
            tensordict.set("next", self._step(tensordict, next_tensordict))
        return tensordict
