"""k networks of one architecture evaluated as one batched network: SAC's twin critics and targets
(`CriticEnsemble`), and the actors of several seeds trained together (`ActorEnsemble`).

`CriticEnsemble` stacks the parameters of k `QCritic`s (plain `MLPCritic`s or `InvariantCritic`s,
with or without LayerNorm) along a new leading dimension and evaluates all k on one input with one
call per layer: nn.Linear and EquivariantLinear become one baddbmm over the k members (the
equivariant weights of all k expanded from their orbit parameters by one matmul), RegularLinear
one pair of Fourier matmuls and one baddbmm over the (|G| × k) blocks, LayerNorm and ReLU one
call on the (k, batch, features) activations, BatchRenorm one layer with k members (statistics per
member). The arithmetic is the members' own, so the values
equal the k separate critics' to float round-off, and an invariant member stays exactly invariant.

Parameters are named like the members' (``net.<layer>.<name>``), each the members' tensors stacked
(`torch.stack`, along `stack_dim`: 0, except RegularLinear's weight, stacked along 1 so that its
(|G|, k) blocks are one view). `stack_state_dicts` / `unstack_state_dicts` convert to and from the
k members' state dicts (old SAC checkpoints kept the two critics apart), `unstack` rebuilds them.
"""
from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from symslip.nets.equivariant import EquivariantLinear, RegularLinear
from symslip.nets.mlp import LOG_STD_MAX, LOG_STD_MIN, GaussianActor, QCritic
from symslip.nets.norm import BatchRenorm


class _Stacked(nn.Module):
    """One layer of k members: parameters `names` of the members stacked along `stack_dims`."""

    stack_dims: dict[str, int] = {}

    def __init__(self, members: Sequence[nn.Module], names: Sequence[str]) -> None:
        super().__init__()
        self.k = len(members)
        for name in names:
            dim = self.stack_dims.get(name, 0)
            self.register_parameter(name, nn.Parameter(
                torch.stack([m._parameters[name].detach() for m in members], dim).clone()))

    def member_tensor(self, name: str, tensor: Tensor, i: int) -> Tensor:
        """Member i's slice of the stacked `tensor` (this layer's parameter `name`, or a tensor of
        its shape such as an optimizer moment)."""
        return tensor.select(self.stack_dims.get(name, 0), i)

    def stack_tensors(self, name: str, tensors: Sequence[Tensor]) -> Tensor:
        return torch.stack(list(tensors), self.stack_dims.get(name, 0))


STACKED_LAYERS = (_Stacked, BatchRenorm)
"""Layers whose parameters (and buffers) are the members' stacked, with ``member_tensor`` / ``stack_tensors``."""


class StackedLinear(_Stacked):
    """k nn.Linear: weight (k, out, in), bias (k, out)."""

    def __init__(self, members: Sequence[nn.Linear]) -> None:
        super().__init__(members, ["weight"] + (["bias"] if members[0].bias is not None else []))

    def forward(self, x: Tensor) -> Tensor:
        """x (batch, in), the same for every member, or (k, batch, in) -> (k, batch, out)."""
        p = self._parameters
        w, b = p["weight"], p.get("bias")
        if x.dim() == 2:
            x = x.expand(self.k, *x.shape)
        if b is None:
            return torch.bmm(x, w.transpose(1, 2))
        return torch.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2))


class StackedEquivariantLinear(_Stacked):
    """k EquivariantLinear of signed-permutation representations: weight_theta (k, θ rows, run),
    bias_theta likewise; the selection matrices are the members' (all equal)."""

    def __init__(self, members: Sequence[EquivariantLinear]) -> None:
        first = members[0]
        super().__init__(members, ["weight_theta"] + (["bias_theta"] if first.has_bias else []))
        self.in_features, self.out_features = first.in_features, first.out_features
        self.transposed, self.has_bias = first.transposed, first.has_bias
        for name in ("weight_select", "bias_select") if first.has_bias else ("weight_select",):
            self.register_buffer(name, first._buffers[name].clone(), persistent=False)

    def expand(self) -> tuple[Tensor, Tensor | None]:
        """The members' transposed weights (k, in, out) and biases (k, 1, out) or None, all built
        from their orbit parameters by one matmul each."""
        p, buf, k = self._parameters, self._buffers, self.k
        w = torch.matmul(buf["weight_select"], p["weight_theta"])  # (k, runs, run) in one bmm
        if self.transposed:
            wt = w.view(k, self.in_features, self.out_features)
        else:
            wt = w.view(k, self.out_features, self.in_features).transpose(1, 2)
        if not self.has_bias:
            return wt, None
        return wt, torch.matmul(buf["bias_select"], p["bias_theta"]).view(k, 1, self.out_features)

    def forward(self, x: Tensor) -> Tensor:
        wt, b = self.expand()
        if x.dim() == 2:
            x = x.expand(self.k, *x.shape)
        return torch.bmm(x, wt) if b is None else torch.baddbmm(b, x, wt)


class StackedRegularLinear(_Stacked):
    """k RegularLinear: weight (|G|, k, c_in, c_out) (stacked along dim 1, so the (element, member)
    blocks are one (|G|·k, c_in, c_out) view), bias (k, c_out)."""

    stack_dims = {"weight": 1}

    def __init__(self, members: Sequence[RegularLinear]) -> None:
        first = members[0]
        super().__init__(members, ["weight"] + (["bias"] if first.bias is not None else []))
        self.in_features, self.out_features = first.in_features, first.out_features
        for name in ("q", "q_inv", "bias_basis"):
            self.register_buffer(name, first._buffers[name].clone(), persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        """x (k, batch, |G|·c_in), element-major features -> (k, batch, |G|·c_out): the members'
        own Fourier computation (x̂ = Q⁻¹x, ŷ = bias + x̂ w, y = Qŷ), all k in each call."""
        p, buf, k = self._parameters, self._buffers, self.k
        w, b = p["weight"], p.get("bias")
        n_g, _, c_in, c_out = w.shape
        if x.dim() == 2:
            x = x.expand(k, *x.shape)
        n = x.shape[1]
        # (k·n, |G|, c_in) -> (|G|, k·n·c_in): blocks ordered (element, member), as w's view
        xh = buf["q_inv"].mm(x.reshape(k * n, n_g, c_in).transpose(0, 1).reshape(n_g, k * n * c_in))
        xh, w = xh.view(n_g * k, n, c_in), w.reshape(n_g * k, c_in, c_out)
        if b is None:
            yh = torch.bmm(xh, w)
        else:
            yh = torch.baddbmm((buf["bias_basis"].view(n_g, 1, 1, 1) * b.view(1, k, 1, c_out))
                               .view(n_g * k, 1, c_out), xh, w)
        y = buf["q"].mm(yh.view(n_g, k * n * c_out)).view(n_g, k * n, c_out).transpose(0, 1)
        return y.reshape(k, n, self.out_features)


class StackedMembers(nn.Module):
    """Fallback for any other layer (e.g. EquivariantLinear's dense Reynolds form): the k members
    kept apart, each applied to its own slice. Parameters ``members.<i>.<name>``."""

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        self.members = nn.ModuleList(copy.deepcopy(m) for m in members)

    def forward(self, x: Tensor) -> Tensor:
        if x.dim() == 2:
            return torch.stack([m(x) for m in self.members])
        return torch.stack([m(xi) for m, xi in zip(self.members, x.unbind(0))])


class StackedLayerNorm(nn.Module):
    """LayerNorm without affine parameters, over the last dim of (k, batch, features)."""

    def __init__(self, member: nn.LayerNorm) -> None:
        super().__init__()
        self.normalized_shape, self.eps = tuple(member.normalized_shape), member.eps

    def forward(self, x: Tensor) -> Tensor:
        return F.layer_norm(x, self.normalized_shape, None, None, self.eps)


def _stack_layer(members: Sequence[nn.Module]) -> nn.Module:
    first = members[0]
    if any(type(m) is not type(first) for m in members):
        raise TypeError(f"ensemble members differ in layer types: {[type(m).__name__ for m in members]}")
    if isinstance(first, nn.ReLU):
        return nn.ReLU()
    if isinstance(first, nn.LayerNorm) and not first.elementwise_affine:
        return StackedLayerNorm(first)
    if isinstance(first, BatchRenorm):
        return BatchRenorm.stack(list(members))
    if isinstance(first, nn.Linear):
        return StackedLinear(members)
    if isinstance(first, EquivariantLinear) and first.permutation:
        return StackedEquivariantLinear(members)
    if isinstance(first, RegularLinear):
        return StackedRegularLinear(members)
    return StackedMembers(members)


class Ensemble(nn.Module):
    """k members of one architecture, each a module whose ``net`` is an nn.Sequential, as one network:
    ``net`` holds the members' layers stacked (`_stack_layer`). Built from the members (their current
    weights are copied in); `unstack()` gives them back. Subclasses define ``forward``."""

    member_type: type = nn.Module

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        name = type(self).__name__
        if len(members) < 1 or not all(isinstance(m, self.member_type) for m in members):
            raise TypeError(f"{name} needs one or more {self.member_type.__name__} members")
        first = members[0]
        if any(len(m.net) != len(first.net) for m in members):
            raise TypeError("ensemble members have different numbers of layers")
        self.k, self.obs_dim, self.act_dim, self.hidden = len(members), first.obs_dim, first.act_dim, first.hidden
        self.net = nn.Sequential(*(_stack_layer(layers) for layers in zip(*(m.net for m in members))))
        # a member-shaped template for unstack(); kept in a list so it is no submodule
        self._template = [copy.deepcopy(first).requires_grad_(False)]

    # --- conversion to and from the k members ---------------------------------------------------

    def member_state_dict(self, state: dict[str, Tensor], i: int) -> dict[str, Tensor]:
        """Member i's state dict from a state dict of this ensemble (or tensors of its shapes)."""
        out = {}
        for name, tensor in state.items():
            owner, leaf, _ = self._locate(name)
            if isinstance(owner, STACKED_LAYERS):
                out[name] = owner.member_tensor(leaf, tensor, i)
            else:  # StackedMembers
                j, member, rest = owner
                if member == i:
                    out[f"net.{j}.{rest}"] = tensor
        return out

    def unstack_state_dicts(self, state: dict[str, Tensor] | None = None) -> list[dict[str, Tensor]]:
        """The k members' state dicts (of `state`, by default this ensemble's own)."""
        state = self.state_dict() if state is None else state
        return [self.member_state_dict(state, i) for i in range(self.k)]

    def stack_state_dicts(self, states: Sequence[dict[str, Tensor]],
                          names: Sequence[str] | None = None) -> dict[str, Tensor]:
        """This ensemble's state dict (its entries `names`, by default all) from k members' state
        dicts (or tensors of their shapes, e.g. optimizer moments). KeyError if a member lacks one."""
        if len(states) != self.k:
            raise ValueError(f"{len(states)} member state dicts for an ensemble of {self.k}")
        out = {}
        for name in self.state_dict() if names is None else names:
            owner, leaf, _ = self._locate(name)
            if isinstance(owner, STACKED_LAYERS):
                out[name] = owner.stack_tensors(leaf, [s[name] for s in states])
            else:
                j, member, rest = owner
                out[name] = states[member][f"net.{j}.{rest}"]
        return out

    def _locate(self, name: str):
        """(stacked layer, leaf, name) for stacked parameters, ((j, member, rest), None, name) for
        a parameter of a StackedMembers layer."""
        parts = name.split(".")
        layer = self.net[int(parts[1])]
        if isinstance(layer, StackedMembers):
            return (int(parts[1]), int(parts[3]), ".".join(parts[4:])), None, name
        if isinstance(layer, STACKED_LAYERS) and len(parts) == 3:
            return layer, parts[2], name
        raise KeyError(f"{name} is no parameter of the ensemble")

    def member_parameter_names(self) -> list[str]:
        """The members' parameter names, in their `named_parameters()` order."""
        return [name for name, _ in self._template[0].named_parameters()]

    def unstack(self) -> list[nn.Module]:
        """The k members as separate critics, with copies of the current weights."""
        members = []
        for state in self.unstack_state_dicts():
            member = copy.deepcopy(self._template[0]).requires_grad_(True)
            member.load_state_dict({k: v.clone() for k, v in state.items()})
            members.append(member.to(next(self.parameters()).device))
        return members

    def _apply(self, fn, recurse=True):  # keep the template on the ensemble's device and dtype
        self._template[0]._apply(fn, recurse)
        return super()._apply(fn, recurse)


class CriticEnsemble(Ensemble):
    """k critics (`QCritic`, same architecture) as one network: (obs, act) -> Q of shape (k, batch)."""

    member_type = QCritic

    def forward(self, obs: Tensor, act: Tensor) -> Tensor:
        """obs (batch, obs_dim), act (batch, act_dim), the same for every member, or (k, batch, ·)
        one batch per member -> (k, batch)."""
        return self.net(torch.cat([obs, act], dim=-1)).squeeze(-1)


class ActorEnsemble(Ensemble):
    """k Gaussian actors (`GaussianActor`, same architecture) as one network:
    obs -> (mean, log_std), each (k, batch, act_dim); log_std clamped as the members clamp it."""

    member_type = GaussianActor

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """obs (batch, obs_dim), the same for every member, or (k, batch, obs_dim)."""
        mean, log_std = self.net(obs).split(self.act_dim, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
