"""Invariant Q critic: Q(ρ_S(g)s, ρ_A(g)a) = Q(s, a)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from escnn.group import Representation

from symslip.nets.equivariant import block_diag, common_group, equivariant_mlp, rep_matrices
from symslip.nets.mlp import QCritic


class InvariantCritic(QCritic):
    """(obs, act) -> Q (batch,), exactly invariant under the group acting on (obs, act);
    ``norm``: the hidden layers' normalisation (`NORMS`: LayerNorm without affine parameters, or
    BatchRenorm with statistics per channel over the group's copies), which commutes with the
    permutations of their regular-representation features."""

    def __init__(self, obs_rep: Representation, act_rep: Representation,
                 hidden: Sequence[int] = (256, 256), norm: str = "none") -> None:
        group = common_group(obs_rep, act_rep)
        in_mats = block_diag(rep_matrices(obs_rep), rep_matrices(act_rep))
        trivial = np.ones((group.order(), 1, 1))
        super().__init__(equivariant_mlp(in_mats, trivial, group, hidden, norm),
                         obs_rep.size, act_rep.size, hidden)
