"""Equivariant actor, invariant critic, plain MLP baselines, export to plain torch."""
from symslip.nets.actor import EquivariantActor
from symslip.nets.critic import InvariantCritic
from symslip.nets.ensemble import CriticEnsemble
from symslip.nets.equivariant import (EquivariantLinear, RegularLinear, RepLike, block_diag,
                                      common_group, equivariant_mlp, fourier_diagonal,
                                      regular_matrices, rep_matrices, signed_permutation)
from symslip.nets.export import export
from symslip.nets.norm import NORMS, BatchRenorm
from symslip.nets.mlp import (LOG_STD_MAX, LOG_STD_MIN, GaussianActor, MLPActor, MLPCritic,
                              QCritic, mlp)

__all__ = ["NORMS", "BatchRenorm", "EquivariantActor", "InvariantCritic", "CriticEnsemble", "EquivariantLinear", "RegularLinear", "RepLike",
           "block_diag", "common_group", "equivariant_mlp", "fourier_diagonal",
           "regular_matrices", "rep_matrices", "signed_permutation", "export", "LOG_STD_MAX",
           "LOG_STD_MIN", "GaussianActor", "MLPActor", "MLPCritic", "QCritic", "mlp"]
