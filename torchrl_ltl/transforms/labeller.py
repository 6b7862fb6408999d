"""Labeller: the labelling function of a PL-POMDP for any TorchRL env, as a transform and as a function."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Categorical, Composite
from torchrl.envs import Transform

from ..automata import MAX_PROPOSITIONS
from ..errors import ConfigError, ProbabilityError, ShapeError, TooManyPropositionsError
from ._checks import group_of, keep_unreset, parent_env, require, spec_entry

__all__ = ["Labeller", "sample_labels"]


def sample_labels(probs: torch.Tensor, num_aps: int, *, generator: torch.Generator | None = None) -> torch.Tensor:
    """Label bitmasks (bit ``i`` = proposition ``i`` holds) drawn from label probabilities, for a whole batch.

    ``probs`` takes one of two forms, told apart by its last dim:

    * ``[*B, num_aps]``: the probability that each proposition holds, drawn independently (a bool tensor
      is a deterministic valuation);
    * ``[*B, 2**num_aps]``: a distribution over the ``2**num_aps`` labels, the PL-POMDP's ``P_L(s, ·)``
      (propositions may be correlated, e.g. "a or b, never both").

    A row whose probabilities are all 0 or 1 is a static event of the PL-POMDP (the same label every
    time); any other row is a dynamic one, drawn afresh at every call.

    Args:
        probs: the probabilities, float (or bool for the first form).
        num_aps: the number of propositions.
        generator: the generator of the draws (torch's global one when None).

    Returns:
        long ``[*B]``.

    Raises:
        ShapeError: a last dim that is neither ``num_aps`` nor ``2**num_aps``.
        ProbabilityError: probabilities outside ``[0, 1]``, or label distributions not summing to 1.

    Examples:
        >>> import torch
        >>> sample_labels(torch.tensor([[1.0, 0.0], [1.0, 1.0]]), 2).tolist()   # {a}, {a, b}
        [1, 3]
        >>> sample_labels(torch.tensor([[0.0, 0.0, 0.0, 1.0]]), 2).tolist()     # P_L puts 1 on {a, b}
        [3]
    """
    if probs.dtype == torch.bool:
        probs = probs.float()
    if not probs.dtype.is_floating_point:
        raise ShapeError(f"label probabilities must be float or bool, got dtype {probs.dtype}.")
    width = probs.shape[-1] if probs.dim() else None
    if width not in (num_aps, 2**num_aps):
        raise ShapeError(
            f"label probabilities have shape {list(probs.shape)}: the last dim must be {num_aps} (one probability "
            f"per proposition) or {2**num_aps} (a distribution over the 2**{num_aps} labels)."
        )
    if bool(((probs < 0) | (probs > 1) | probs.isnan()).any()):
        bad = probs[(probs < 0) | (probs > 1) | probs.isnan()][:5].tolist()
        raise ProbabilityError(f"label probabilities must lie in [0, 1], got {bad}.")
    if width == num_aps:
        uniform = torch.rand(probs.shape, generator=generator, dtype=probs.dtype, device=probs.device)
        bits = 1 << torch.arange(num_aps, device=probs.device)
        return ((uniform < probs).long() * bits).sum(-1)
    total = probs.sum(-1)
    if bool(((total - 1).abs() > 1e-5).any()):
        raise ProbabilityError(
            f"label distributions over the {width} labels must sum to 1, got sums {total.flatten()[:5].tolist()}."
        )
    flat = probs.reshape(-1, width)
    return torch.multinomial(flat, 1, generator=generator).reshape(probs.shape[:-1])


class Labeller(Transform):
    """The labelling function of a PL-POMDP on any env: maps its data to a label over named propositions.

    ``fn(*[tensordict[key] for key in in_keys])`` returns label probabilities for the whole batch (see
    :func:`sample_labels`): ``[*B, |AP|]`` per-proposition probabilities (or bools), or a ``[*B, 2**|AP|]``
    distribution over labels. The transform draws the label bitmask ``label_key`` (long ``[*B]``, bit ``i``
    = ``aps[i]``) at every reset and step. Probabilities of 0 and 1 give static events; any other value is
    a dynamic event, drawn afresh each step (the PL-POMDP's label noise); draws use ``generator`` (torch's
    global generator by default, so ``torch.manual_seed`` reproduces them).

    The inputs may be the agent's observation (a detector: "the camera sees red") or privileged state
    (the ground truth of the world: "the robot stands on the red tile"); the label is what the automaton
    reads, never what the policy sees. On rows held for an ε-jump of :class:`LDGBAProduct` (the input's
    ``hold_key`` is True) the world did not move and the label is kept, not redrawn. The label is part of
    the state (observation and state specs), so batched envs and partial resets keep it consistent.

    :class:`LDGBAProduct` placed after it reads the proposition names from it: ``Labeller`` +
    :class:`LDGBAProduct` + the memories turn any TorchRL env into a product env (wrap an env without a
    ``hold`` input in :class:`~torchrl_ltl.envs.HoldWrapper` for ε-jumps as actions).

    Offline, calling the transform labels the tensordict and its ``"next"`` entry, if any.

    Args:
        fn: the labelling function, vectorised over the batch.
        aps: the proposition names, in bit order (at most 16).
        in_keys: the entries ``fn`` reads (default ``["observation"]``).
        out_key: the label bitmask.
        hold_key: the ε-jump hold flag of the step input.
        generator: the generator of the draws.

    Raises:
        ConfigError: a non-callable ``fn``, bad or repeated names, no ``in_keys``.
        TooManyPropositionsError: more than 16 propositions.
        ShapeError, ProbabilityError: ``fn`` returns something that is not label probabilities.

    Examples:
        >>> import torch
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> # CartPole: "left" when the cart is left of the centre, "fast" with probability |velocity| (noisy).
        >>> def cart(observation):
        ...     return torch.stack([(observation[..., 0] < 0).float(), observation[..., 1].abs().clamp(max=1)], -1)
        >>> env = TransformedEnv(GymEnv("CartPole-v1"), Labeller(cart, aps=["left", "fast"]))
        >>> td = env.reset()
        >>> td["label"].dtype, env.observation_spec["label"].n
        (torch.int64, 4)
        >>> Labeller(cart, aps=["left", "fast"])(td.clone())["label"].item() == td["label"].item()
        True
    """

    def __init__(
        self,
        fn: Callable[..., torch.Tensor],
        aps: Sequence[str],
        *,
        in_keys: Sequence[NestedKey] | None = None,
        out_key: NestedKey = "label",
        hold_key: NestedKey = "hold",
        generator: torch.Generator | None = None,
    ) -> None:
        if not callable(fn):
            raise ConfigError(f"Labeller: fn must be callable (tensors -> label probabilities), got {fn!r}.")
        if isinstance(aps, str) or not all(isinstance(p, str) and p for p in aps):
            raise ConfigError(f"Labeller: aps must be a sequence of proposition names, got {aps!r}.")
        aps = tuple(aps)
        if not aps or len(set(aps)) != len(aps):
            raise ConfigError(f"Labeller: aps must be distinct names, at least one, got {list(aps)}.")
        if len(aps) > MAX_PROPOSITIONS:
            raise TooManyPropositionsError(
                f"Labeller: {len(aps)} propositions; at most {MAX_PROPOSITIONS} fit the label lookup tables."
            )
        in_keys = ["observation"] if in_keys is None else list(in_keys)
        if not in_keys:
            raise ConfigError("Labeller: in_keys is empty; name the entries fn reads, e.g. ['observation'].")
        if generator is not None and not isinstance(generator, torch.Generator):
            raise ConfigError(f"Labeller: generator must be a torch.Generator or None, got {generator!r}.")
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.fn = fn
        self.aps = aps
        self.hold_key = hold_key
        self.generator = generator
        self._group = group_of(out_key)

    @property
    def out_key(self) -> NestedKey:
        return self.out_keys[0]

    # ------------------------------------------------------------------ specs
    def _add_spec(self, composite: Composite, source: Composite) -> Composite:
        for key in self.in_keys:
            spec_entry(source, key, "Labeller", "an input of the labelling function")
        holder = source[self._group] if self._group else source
        composite[self.out_key] = Categorical(2 ** len(self.aps), shape=holder.shape, device=source.device)
        return composite

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        return self._add_spec(observation_spec, observation_spec)

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        # The label is state: a held row keeps it, and batched envs send it back to their workers.
        parent = parent_env(self, "to read the specs of its inputs")
        input_spec = input_spec.clone()
        source = parent.full_observation_spec.clone()
        source.update(input_spec["full_state_spec"])
        self._add_spec(input_spec["full_state_spec"], source)
        return input_spec

    # ------------------------------------------------------------------ data
    def label(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The label bitmask of ``tensordict``'s entries (a fresh draw for dynamic events)."""
        inputs = [require(tensordict, key, "Labeller", "an input of the labelling function") for key in self.in_keys]
        probs = torch.as_tensor(self.fn(*inputs))
        holder = tensordict.get(self._group) if self._group else tensordict
        batch = holder.batch_size
        if probs.shape[:-1] != batch:
            raise ShapeError(
                f"Labeller: fn returned shape {list(probs.shape)} for a batch {list(batch)}; it must return "
                f"[{', '.join(map(str, [*batch, len(self.aps)]))}] (one probability per proposition) or "
                f"[..., {2 ** len(self.aps)}] (a distribution over labels)."
            )
        return sample_labels(probs, len(self.aps), generator=self.generator).to(tensordict.device or probs.device)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        tensordict_reset.set(self.out_key, keep_unreset(tensordict, self.out_key, self.label(tensordict_reset)))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        label = self.label(next_tensordict)
        hold = tensordict.get(self.hold_key, None)
        if hold is not None and bool(hold.any()):
            label = torch.where(hold.reshape(label.shape), tensordict.get(self.out_key, label), label)
        next_tensordict.set(self.out_key, label)
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(self.out_key, self.label(tensordict))
        next_tensordict = tensordict.get("next", None)
        if next_tensordict is not None:
            next_tensordict.set(self.out_key, self.label(next_tensordict))
        return tensordict

    def __repr__(self) -> str:
        name = getattr(self.fn, "__name__", type(self.fn).__name__)
        return (
            f"{type(self).__name__}(fn={name}, aps={list(self.aps)}, in_keys={self.in_keys}, out_key={self.out_key!r})"
        )
