"""Auto-resets that redraw only the rows that end: ``maybe_reset`` for envs whose rows reset independently.

TorchRL's ``maybe_reset`` resets the whole batch and merges it back: the env redraws every row, every
transform rebuilds its full-batch state, and ``_update_during_reset`` runs a ``where`` over every key. With a
few rows of thousands ending per step, that is most of a step's cost. Here the rows that end are reset on
their own (a batch of ``k`` rows through the env's and the transforms' usual reset code) and written back by
index; the other rows are not touched.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv

__all__ = ["RowResetEnv", "reset_done_rows", "resets_rows"]


def resets_rows(transform: Transform) -> bool:
    """Whether ``transform``'s ``_reset`` may run on the ending rows alone (a sub-batch of the env's rows).

    True for transforms that declare ``resets_rows = True`` (their reset state lives in the tensordict and
    each row's depends on that row only, as for :class:`~torchrl_ltl.transforms.LDGBAProduct`) and for a
    ``Compose`` of such transforms.
    """
    if isinstance(transform, Compose):
        return all(resets_rows(t) for t in transform.transforms)
    return getattr(transform, "resets_rows", False) is True and not transform.enable_inv_on_reset


def reset_done_rows(
    env: EnvBase, tensordict: TensorDictBase, reset_rows: Callable[[torch.Tensor, dict], TensorDictBase]
) -> TensorDictBase | None:
    """``env.maybe_reset(tensordict)`` for the rows whose root ``"done"`` is True, or None where it does not apply.

    ``reset_rows(index, merged)`` resets the rows ``index`` (long ``[k]``) and returns their reset outputs (a
    tensordict of batch ``[k]`` holding the env's observation and done keys). They replace those rows of
    ``tensordict``; the entries it has and the reset does not write (the action) become zeros there when
    some rows go on, and stay when every row resets, as in TorchRL's merge. Each changed entry is a new
    tensor: after ``step_mdp`` the root entries are also the ``("next", ...)`` entries of the transition
    just returned, which must keep the final step.

    ``reset_rows`` may also fill ``merged`` with entries it has already written back for the whole batch, as
    an env does for the per-row state it keeps (``merged[key] = (before, fresh, after)``: ``after`` is
    ``before`` with the rows ``index`` replaced by ``fresh``, the tensor the reset outputs hold under
    ``key``). Where ``tensordict`` holds ``before`` itself and the reset outputs still hold ``fresh`` (no
    transform replaced either), ``after`` is taken as it is instead of being computed again.

    Returns None (the caller falls back to TorchRL's reset) when the env's done is not the plain root
    ``done``/``terminated``/``truncated``, the tensordict has a ``"_reset"`` entry or another batch size,
    or it lacks an entry the reset writes.
    """
    if not env._simple_done or len(env.done_keys) != 3 or tensordict.batch_size != env.batch_size:
        return None
    done = tensordict.get("done", None)
    if done is None or "_reset" in tensordict.keys():
        return None
    index = done.reshape(-1).nonzero().squeeze(-1)  # also tells whether any row ended: one op, not two
    if not index.numel():
        return tensordict
    entries = list(tensordict.items(True, True))
    if not _reset_keys(env).issubset(key for key, _ in entries):
        return None
    merged: dict = {}
    fresh = dict(reset_rows(index, merged).items(True, True))
    every_row = index.numel() == done.numel()
    for key, old in entries:
        if not isinstance(old, torch.Tensor):
            continue
        value = fresh.get(key)
        if value is None:
            if not every_row:
                _replace(tensordict, key, old.index_fill(0, index, 0))
            continue
        known = merged.get(key)
        if known is not None and known[0] is old and known[1] is value:
            _replace(tensordict, key, known[2])
            continue
        if value.dtype != old.dtype:
            value = value.to(old.dtype)
        # Every row reset: the fresh rows are the whole batch, in row order.
        _replace(tensordict, key, value.clone() if every_row else old.index_copy(0, index, value))
    return tensordict


def _replace(tensordict: TensorDictBase, key, value: torch.Tensor) -> None:
    """``tensordict.set(key, value)`` for a ``value`` of the shape, dtype and device of the entry it replaces.

    Root entries skip ``set``'s checks, as TorchRL's own ``step_mdp`` does: they cost about 1.5 µs per entry,
    some 25 µs of the 300 µs merge of a product stack's rows at batch 4096 (one thread, measured), and cannot
    fail here (each value is the old entry with some rows replaced, or the env's fresh rows for all of them).
    """
    if isinstance(key, str):
        tensordict._set_str(key, value, validated=True, inplace=False)
    else:
        tensordict.set(key, value)


def _reset_keys(env: EnvBase) -> frozenset:
    """The entries a reset writes: observations and done flags (in the env's cache, which spec changes clear)."""
    keys = env._cache.get("_row_reset_keys")
    if keys is None:
        keys = frozenset([*env.full_observation_spec.keys(True, True), *env.done_keys])
        env._cache["_row_reset_keys"] = keys
    return keys


class RowResetEnv(TransformedEnv):
    """A ``TransformedEnv`` whose auto-resets (``step_and_maybe_reset``, collectors) reset only the ending rows.

    Where the base env has ``_reset_rows(index)`` (as :class:`~torchrl_ltl.envs.PLPOMDPEnv`) and every
    transform resets row by row (:func:`resets_rows`), :meth:`maybe_reset` redraws the rows whose ``done``
    is True, runs the transforms' ``_reset`` on those rows alone and writes them back by index
    (:func:`reset_done_rows`): no full-batch redraw, no merge over every key. The result is the one
    TorchRL's reset gives (same draws, same values, the other rows untouched). Anything else, and explicit
    ``reset()`` calls, go through ``TransformedEnv`` unchanged.

    Examples:
        >>> import torch
        >>> from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
        >>> from torchrl_ltl.transforms import ObservationWindow
        >>> world = PLPOMDPEnv(paper_gridworld("task"), num_envs=3, max_steps=1, seed=0)
        >>> env = RowResetEnv(world, ObservationWindow(2))
        >>> td = env.reset()
        >>> td["action"] = torch.zeros(3, dtype=torch.long)
        >>> out, root = env.step_and_maybe_reset(td)
        >>> out["next", "done"].all().item(), root["done"].any().item()
        (True, False)
        >>> bool((root["observation_window"] == root["observation"][:, None]).all())   # fresh windows
        True
    """

    # TransformedEnv derives its batch size and device from the base env through every transform on each read,
    # and one step_and_maybe_reset reads them four times (about 7 µs a read measured at batch 4096 on one thread,
    # a few per cent of a step); here each is derived once per value of the base env's, in the env's cache, which
    # TorchRL clears whenever the transforms change.
    @property
    def batch_size(self) -> torch.Size:
        return self._derived("batch_size", TransformedEnv.batch_size.fget)

    @batch_size.setter
    def batch_size(self, value: torch.Size) -> None:
        TransformedEnv.batch_size.fset(self, value)

    @property
    def device(self) -> torch.device:
        return self._derived("device", TransformedEnv.device.fget)

    @device.setter
    def device(self, value: torch.device) -> None:
        TransformedEnv.device.fset(self, value)

    def _derived(self, name: str, derive: Callable) -> object:
        base = self.__dict__.get("_modules", {}).get("base_env")
        cache = self.__dict__.get("_cache")
        if base is None or cache is None or self.__dict__["_modules"].get("_transform") is None:
            return derive(self)  # while TransformedEnv is being built
        source = base.__dict__.get(f"_{name}")
        if source is None:  # a base env that derives it too (a TransformedEnv): nothing to key the cache on
            return derive(self)
        known = cache.get(f"_row_reset_{name}")
        if known is None or known[0] is not source:
            known = cache[f"_row_reset_{name}"] = (source, derive(self))
        return known[1]

    def maybe_reset(self, tensordict: TensorDictBase) -> TensorDictBase:
        by_rows = self._cache.get("_resets_rows")
        if by_rows is None:  # cached: the env's cache is cleared whenever its transforms change
            # Looked up on the class: a TransformedEnv base would hand over its own base env's _reset_rows
            # (attribute delegation) and skip its transforms' resets.
            by_rows = getattr(type(self.base_env), "_reset_rows", None) is not None and resets_rows(self.transform)
            self._cache["_resets_rows"] = by_rows
        if by_rows:
            out = reset_done_rows(self, tensordict, self._reset_rows)
            if out is not None:
                return out
        return super().maybe_reset(tensordict)

    def _reset_rows(self, index: torch.Tensor, merged: dict) -> TensorDictBase:
        fresh = self.base_env._reset_rows(index, merged)
        return self.transform._reset(fresh.empty(), fresh)
