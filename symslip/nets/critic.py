"""Invariant Q critic: Q(ρ_S(g)s, ρ_A(g)a) = Q(s, a)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from escnn.group import Representation

from symslip.nets.equivariant import block_diag, common_group, equivariant_mlp, rep_matrices
from symslip.nets.mlp import QCritic


class InvariantCritic(QCritic):
    """(obs, act) -> Q (batch,), exactly invariant under the group acting on (obs, act);
    ``layer_norm``: LayerNorm (no affine) on the hidden layers, which the permutations of their
    regular-representation features leave unchanged (mean and variance are permutation invariant)."""

    def __init__(self, obs_rep: Representation, act_rep: Representation,
                 hidden: Sequence[int] = (256, 256), layer_norm: bool = False) -> None:
        group = common_group(obs_rep, act_rep)
        in_mats = block_diag(rep_matrices(obs_rep), rep_matrices(act_rep))
        trivial = np.ones((group.order(), 1, 1))
        super().__init__(equivariant_mlp(in_mats, trivial, group, hidden, layer_norm),
                         obs_rep.size, act_rep.size, hidden)
