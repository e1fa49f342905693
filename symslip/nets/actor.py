"""Equivariant Gaussian actor: mean ρ_S→ρ_A equivariant, log_std ρ_S→|ρ_A| equivariant."""
from __future__ import annotations

from collections.abc import Sequence

from escnn.group import Representation

from symslip.nets.equivariant import block_diag, common_group, equivariant_mlp, rep_matrices
from symslip.nets.mlp import GaussianActor


class EquivariantActor(GaussianActor):
    """obs -> (mean, log_std) with mean(ρ_S(g)s) = ρ_A(g)mean(s) and
    log_std(ρ_S(g)s) = |ρ_A|(g)log_std(s) (the clamp is elementwise, so it commutes with the
    permutation |ρ_A|(g)); shared regular-representation trunk, one fused [mean, log_std] head."""

    def __init__(self, obs_rep: Representation, act_rep: Representation, std_rep: Representation,
                 hidden: Sequence[int] = (256, 256)) -> None:
        group = common_group(obs_rep, act_rep, std_rep)
        if std_rep.size != act_rep.size:
            raise ValueError(f"std_rep has size {std_rep.size}, act_rep has size {act_rep.size}")
        head = block_diag(rep_matrices(act_rep), rep_matrices(std_rep))
        net = equivariant_mlp(obs_rep, head, group, hidden)
        super().__init__(net, obs_rep.size, act_rep.size, hidden)
