"""Composable symmetry mechanisms for SAC, for any env exposing a :class:`symslip.Symmetry`.

- :class:`SymmetryLoss` (mode ``loss``): the paper's L_sym, an actor-loss regulariser;
- :class:`Augment` (mode ``augment``): a critic batch extended by its images under every g;
- :func:`make_networks` (mode ``equivariant``): equivariant actor and invariant critics.

Each piece is independent; a mode string such as ``"loss+augment"`` simply switches several on.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict
from torch import Tensor, nn

from symslip.groups import Symmetry
from symslip.nets import NORMS, EquivariantActor, InvariantCritic, MLPActor, MLPCritic


CRITIC_NORMS = NORMS
"""Critic hidden-layer normalisation: none (the paper's), LayerNorm (Ball et al. 2023, RLPD) or
batch renormalisation (CrossQ, Bhatt et al. 2024; only with its update, ``update="crossq"``)."""


class SymmetryLoss:
    """L_sym = w · Σ_g E_s[ ‖μ(s) − ρ_A(g)μ(ρ_S(g)⁻¹s)‖ + ‖σ(s) − |ρ_A(g)|σ(ρ_S(g)⁻¹s)‖ ].

    Called with the actor's own (mean, log_std) at ``obs`` so that only the mirrored states need
    a forward pass; the identity term is zero and skipped. Gradients flow through both sides. For
    obs (N, B, ·) of N seeds' actors (an `ActorEnsemble`) it is each seed's L_sym, shape (N,).
    """

    def __init__(self, symmetry: Symmetry, weight: float = 1.0) -> None:
        self.symmetry, self.weight = symmetry, float(weight)
        self.others = symmetry.elements[1:]

    def __call__(self, actor: nn.Module, obs: Tensor, mean: Tensor, log_std: Tensor) -> Tensor:
        sym, k = self.symmetry, len(self.others)
        if k == 0:
            return mean.new_zeros(())
        m_mean, m_log_std = actor(torch.cat([sym.mirror_obs(obs, ~g) for g in self.others], -2))
        m_std = m_log_std.exp()
        target_mean = torch.cat([sym.mirror_action(m, g) for m, g in zip(m_mean.chunk(k, -2), self.others)], -2)
        target_std = torch.cat([sym.mirror_std(s, g) for s, g in zip(m_std.chunk(k, -2), self.others)], -2)
        repeat = (1,) * (obs.dim() - 2) + (k, 1)
        err = torch.linalg.vector_norm(mean.repeat(repeat) - target_mean, dim=-1) \
            + torch.linalg.vector_norm(log_std.exp().repeat(repeat) - target_std, dim=-1)
        return self.weight * err.sum(-1) / obs.shape[-2]


class Augment:
    """A transition batch -> the batch followed by its images under every non-identity g (|G|× as large).

    obs and next_obs are mirrored by ρ_S(g), actions by ρ_A(g); reward and done are invariant.
    """

    def __init__(self, symmetry: Symmetry) -> None:
        self.symmetry = symmetry
        self.others = symmetry.elements[1:]

    def __call__(self, batch: TensorDict) -> TensorDict:
        sym = self.symmetry
        mirror = {"obs": sym.mirror_obs, "next_obs": sym.mirror_obs, "action": sym.mirror_action}
        out = {key: torch.cat([x] + [mirror[key](x, g) if key in mirror else x for g in self.others])
               for key, x in batch.items()}
        return TensorDict(out, batch_size=[batch.batch_size[0] * (1 + len(self.others))])


def make_networks(symmetry: Symmetry, equivariant: bool, hidden: Sequence[int] = (256, 256),
                  critic_norm: str = "none") -> tuple[nn.Module, nn.Module, nn.Module]:
    """(actor, critic1, critic2): equivariant actor + invariant critics, or plain MLPs;
    ``critic_norm`` (`CRITIC_NORMS`) normalises the critics' hidden layers."""
    if critic_norm not in CRITIC_NORMS:
        raise ValueError(f"unknown critic_norm {critic_norm!r}; valid: {', '.join(map(repr, CRITIC_NORMS))}")
    if equivariant:
        return (EquivariantActor(symmetry.obs_rep, symmetry.action_rep, symmetry.std_rep, hidden),
                InvariantCritic(symmetry.obs_rep, symmetry.action_rep, hidden, critic_norm),
                InvariantCritic(symmetry.obs_rep, symmetry.action_rep, hidden, critic_norm))
    obs_dim, act_dim = symmetry.obs_layout.size, symmetry.action_layout.size
    return (MLPActor(obs_dim, act_dim, hidden), MLPCritic(obs_dim, act_dim, hidden, critic_norm),
            MLPCritic(obs_dim, act_dim, hidden, critic_norm))


@torch.no_grad()
def symmetry_error(actor: nn.Module, symmetry: Symmetry, obs: Tensor) -> float:
    """max over g and states of the actor's equivariance error, max-abs over the mean and std entries:
    max(|μ(ρ_S(g)s) − ρ_A(g)μ(s)|, |σ(ρ_S(g)s) − |ρ_A(g)|σ(s)|)."""
    mean, log_std = actor(obs)
    std = log_std.exp()
    err = 0.0
    for g in symmetry.elements[1:]:
        m_mean, m_log_std = actor(symmetry.mirror_obs(obs, g))
        err = max(err, (m_mean - symmetry.mirror_action(mean, g)).abs().max().item(),
                  (m_log_std.exp() - symmetry.mirror_std(std, g)).abs().max().item())
    return err
