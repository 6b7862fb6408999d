"""The state the batched envs keep beyond the tensordict: saved and restored for exact resumes, reset by rows."""

from __future__ import annotations

from tensordict import TensorDictBase

from ..errors import ConfigError
from .row_reset import reset_done_rows

__all__ = ["RowStateMixin"]


class RowStateMixin:
    """``get_extra_state`` / ``set_extra_state`` of an env whose per-row world state is the ``__slots__`` of
    ``self._rows`` (tensors with the env's batch as their first dim) and whose draws come from ``self._rng``;
    ``maybe_reset`` through the env's ``_reset_rows``."""

    def maybe_reset(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Resets the rows of ``tensordict`` whose ``"done"`` is True, those rows only (see :class:`RowResetEnv`)."""
        out = reset_done_rows(self, tensordict, self._reset_rows)
        return super().maybe_reset(tensordict) if out is None else out

    def get_extra_state(self) -> dict:
        """What ``state_dict()`` carries beyond parameters: every row's world state and the generator's state."""
        return {"rows": {name: getattr(self._rows, name).clone() for name in self._rows.__slots__},
                "rng": self._rng.get_state()}  # fmt: skip

    def set_extra_state(self, state: dict) -> None:
        rows = state["rows"]
        expected = self._rows.__slots__
        if set(rows) != set(expected) or rows[expected[0]].shape[0] != self.batch_size[0]:
            raise ConfigError(
                f"{type(self).__name__}: the saved state has {rows[next(iter(rows))].shape[0]} envs, fields "
                f"{sorted(rows)}; this env has {self.batch_size[0]}, fields {sorted(expected)}."
            )
        for name, value in rows.items():
            setattr(self._rows, name, value.to(self.device).clone())
        self._rng.set_state(state["rng"])
