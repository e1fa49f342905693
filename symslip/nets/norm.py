"""Hidden-layer normalisations of the critics: LayerNorm (RLPD) and batch renormalisation (CrossQ).

`BatchRenorm` is Ioffe (2017)'s batch renormalisation as CrossQ uses it (Bhatt et al., ICLR 2024),
for features that are ``blocks`` copies of ``channels`` channels laid out block-major (feature
b·channels + c is channel c of block b; the regular-representation features of an equivariant
network with the group elements as blocks, `regular_matrices`). Its statistics are per channel,
pooled over the batch *and the blocks*, and its affine parameters are per channel, so a group
element's permutation of the blocks commutes with it, in training mode (a sample's contribution
to the batch statistics does not change when it is mirrored) as in evaluation. With one block it
is the ordinary per-feature form. Training mode, batch mean μ_B and std σ_B, running μ, σ::

    x̂ = (x − μ_B) / σ_B · r + d,   r = sg(clip(σ_B / σ, 1/r_max, r_max)),   d = sg(clip((μ_B − μ) / σ, ±d_max))
    μ ← μ + m (μ_B − μ),  σ² ← σ² + m (σ_B² − σ²)

with r = 1, d = 0 (batch normalisation) for the first ``warmup`` training batches; evaluation uses
x̂ = (x − μ) / σ. Then y = γ x̂ + β. torchrl's ``BatchRenorm1d`` is per feature only, and its warm-up
factor keeps growing past 1 (0.15: ``num_batches_tracked`` is clamped out of place), so it is not used.

`members` > 0 stacks that many independent layers along a leading dimension (inputs
(members, batch, features)), as `CriticEnsemble` evaluates its critics.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn


NORMS = ("none", "layer", "batch_renorm")
"""Hidden-layer normalisations: none, LayerNorm without affine parameters, `BatchRenorm`."""


def hidden_norm(norm: str, width: int, blocks: int = 1) -> list[nn.Module]:
    """The normalisation layer ``norm`` of a hidden layer of ``width`` features, ``blocks`` copies
    of width / blocks channels (the regular representation's; LayerNorm's mean and variance over
    all features commute with their permutations anyway): [] for "none"."""
    if norm not in NORMS:
        raise ValueError(f"unknown norm {norm!r}; valid: {', '.join(map(repr, NORMS))}")
    if norm == "layer":
        return [nn.LayerNorm(width, elementwise_affine=False)]
    if norm == "batch_renorm":
        return [BatchRenorm(width // blocks, blocks)]
    return []


class BatchRenorm(nn.Module):
    """Batch renormalisation over (…, batch, blocks·channels), statistics per channel (see module)."""

    def __init__(self, channels: int, blocks: int = 1, members: int = 0, momentum: float = 0.01,
                 eps: float = 1e-3, max_r: float = 3.0, max_d: float = 5.0, warmup: int = 10_000) -> None:
        super().__init__()
        if channels < 1 or blocks < 1 or members < 0:
            raise ValueError(f"BatchRenorm needs channels, blocks >= 1 and members >= 0, got "
                             f"{channels}, {blocks}, {members}")
        self.channels, self.blocks, self.members = channels, blocks, members
        self.momentum, self.eps, self.max_r, self.max_d, self.warmup = momentum, eps, max_r, max_d, warmup
        shape = (members, channels) if members else (channels,)
        self.weight = nn.Parameter(torch.ones(shape))
        self.bias = nn.Parameter(torch.zeros(shape))
        self.register_buffer("running_mean", torch.zeros(shape))
        self.register_buffer("running_var", torch.ones(shape))
        self.register_buffer("batches", torch.zeros((), dtype=torch.long))

    @property
    def features(self) -> int:
        return self.blocks * self.channels

    def forward(self, x: Tensor) -> Tensor:
        lead = (self.members,) if self.members else ()
        if tuple(x.shape[:-2]) != lead or x.shape[-1] != self.features:
            raise ValueError(f"BatchRenorm of {self.features} features{' x %d members' % self.members if lead else ''} "
                             f"got input of shape {tuple(x.shape)}")
        k, n = (self.members or 1), x.shape[-2]
        xs = x.reshape(k, n * self.blocks, self.channels)

        def per_channel(t: Tensor) -> Tensor:  # a (…, channels) tensor broadcast over batch and blocks
            return t.view(k, 1, self.channels)
        weight, bias = per_channel(self.weight), per_channel(self.bias)
        running_mean, running_std = per_channel(self.running_mean), per_channel((self.running_var + self.eps).sqrt())
        if self.training:
            # statistics over batch and blocks as matmuls with a row of 1/N: ~2x faster here than var_mean
            # over those dimensions (a strided reduction), with the same numbers on any number of threads
            row = xs.new_full((k, 1, n * self.blocks), 1.0 / (n * self.blocks))
            mean = torch.bmm(row, xs)
            xs = xs - mean
            var = torch.bmm(row, xs * xs)
            std = (var + self.eps).sqrt()
            scale, shift = weight / std, bias
            if self.batches >= self.warmup:
                with torch.no_grad():
                    r = (std / running_std).clamp(1.0 / self.max_r, self.max_r)
                    d = ((mean - running_mean) / running_std).clamp(-self.max_d, self.max_d)
                scale, shift = scale * r, bias + weight * d
            with torch.no_grad():
                self.running_mean.lerp_(mean.detach().view_as(self.running_mean), self.momentum)
                self.running_var.lerp_(var.detach().view_as(self.running_var), self.momentum)
                self.batches += 1
        else:
            scale = weight / running_std
            shift = bias - running_mean * scale
        return torch.addcmul(shift, xs, scale).reshape(x.shape)

    @classmethod
    def stack(cls, members: list["BatchRenorm"]) -> "BatchRenorm":
        """One layer holding ``members`` (same shape, unstacked) along a leading dimension, with
        copies of their parameters and statistics."""
        first = members[0]
        if first.members or any((m.channels, m.blocks, m.members) != (first.channels, first.blocks, 0)
                                for m in members):
            raise ValueError("BatchRenorm.stack needs unstacked layers of one shape")
        out = cls(first.channels, first.blocks, len(members), first.momentum, first.eps, first.max_r,
                  first.max_d, first.warmup)
        with torch.no_grad():
            for name in ("weight", "bias", "running_mean", "running_var"):
                getattr(out, name).copy_(torch.stack([getattr(m, name) for m in members]))
            out.batches.fill_(int(first.batches))
        return out

    # the interface of `CriticEnsemble`'s stacked layers (state dicts to and from the members')
    def member_tensor(self, name: str, tensor: Tensor, i: int) -> Tensor:
        return tensor if name == "batches" else tensor[i]

    def stack_tensors(self, name: str, tensors: list[Tensor]) -> Tensor:
        return tensors[0] if name == "batches" else torch.stack(list(tensors))

    def extra_repr(self) -> str:
        return (f"channels={self.channels}, blocks={self.blocks}, members={self.members}, "
                f"momentum={self.momentum}, warmup={self.warmup}")
