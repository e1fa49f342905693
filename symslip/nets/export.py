"""Export any actor/critic/layer of this package to plain torch (nn.Linear and ReLU only)."""
from __future__ import annotations

import copy

import torch
from torch import nn

from symslip.nets.equivariant import EquivariantLinear, RegularLinear
from symslip.nets.mlp import GaussianActor, MLPActor, MLPCritic, QCritic
from symslip.nets.norm import BatchRenorm


@torch.no_grad()
def export(module: nn.Module) -> nn.Module:
    """A plain torch module computing the same function as `module`, independent of it.

    EquivariantLinear, RegularLinear -> nn.Linear; actors -> MLPActor; critics -> MLPCritic;
    nn.Sequential is exported child by child; plain nn.Linear / nn.ReLU / nn.LayerNorm and
    BatchRenorm (plain torch already) are copied.
    """
    if isinstance(module, (EquivariantLinear, RegularLinear)):
        weight, bias = module.expand()
        linear = nn.Linear(module.in_features, module.out_features, bias=bias is not None,
                           device=weight.device, dtype=weight.dtype)
        linear.weight.copy_(weight)
        if bias is not None:
            linear.bias.copy_(bias)
        return linear
    if isinstance(module, nn.Sequential):
        return nn.Sequential(*(export(m) for m in module))
    if isinstance(module, (nn.Linear, nn.ReLU, nn.LayerNorm, BatchRenorm, MLPActor, MLPCritic)):
        return copy.deepcopy(module)
    if isinstance(module, (GaussianActor, QCritic)):
        plain = (MLPActor if isinstance(module, GaussianActor) else MLPCritic)(
            module.obs_dim, module.act_dim, module.hidden)
        plain.net = export(module.net)
        plain.train(module.training)
        return plain
    raise TypeError(f"cannot export {type(module).__name__}: expected an actor, critic, "
                    f"EquivariantLinear, RegularLinear, nn.Sequential, nn.Linear, nn.ReLU, nn.LayerNorm or BatchRenorm")
