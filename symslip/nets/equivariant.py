"""Exact G-equivariant linear layers for finite groups, cheap enough for SAC training.

A linear map W is G-equivariant when W ρ_in(g) = ρ_out(g) W for every g. When both
representations are signed permutations (the case for every rep of a reflection group acting
on joints, momenta and contacts, and for the regular representation of the hidden features),
the group acts on the entries of W with signs; an equivariant W is constant (up to sign) on
every orbit of entries and zero on orbits that contain an entry and its negative. The layer
therefore stores exactly one free parameter per orbit and builds W from contiguous runs of
them, selected with their signs by one small matmul (a ±1 selection matrix of runs × θ rows): no
basis expansion. Representations that are not signed permutations fall back to a dense Reynolds
projection W = 1/|G| Σ_g ρ_out(g) V ρ_in(g)⁻¹.

Between hidden layers (copies of the regular representation) of a group whose irreps are all
1-dimensional (C1, C2, K4), `RegularLinear` works in the Fourier basis instead, where the map is
block diagonal: |G| times fewer multiply-adds than the dense layer, and no weight to build.

Nothing is cached: weights are materialised at every forward, with or without grad, so
in-place parameter updates of any kind (optimizer steps, Polyak averaging through `.data`)
are always seen.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from escnn.group import Group, Representation
from torch import Tensor, nn

from symslip.nets.norm import hidden_norm

RepLike = Representation | np.ndarray
"""An escnn representation, or the stack (|G|, d, d) of its matrices in `group.elements` order."""

_TOL = 1e-6


def rep_matrices(rep: RepLike) -> np.ndarray:
    """The matrices ρ(g) for g in `rep.group.elements`, shape (|G|, d, d), float64."""
    if isinstance(rep, Representation):
        return np.stack([np.asarray(rep(g), dtype=np.float64) for g in rep.group.elements])
    mats = np.asarray(rep, dtype=np.float64)
    if mats.ndim != 3 or mats.shape[1] != mats.shape[2]:
        raise ValueError(f"representation matrices must have shape (|G|, d, d), got {mats.shape}")
    return mats


def regular_matrices(group: Group, copies: int) -> np.ndarray:
    """`copies` copies of the regular representation, laid out element-major.

    Feature index g·copies + i holds channel i at group element g, so ρ(h) moves whole
    contiguous channel blocks (P_reg(h) ⊗ I); this is what lets weights be gathered in runs.
    """
    reg = rep_matrices(group.regular_representation)
    eye = np.eye(copies)
    return np.stack([np.kron(m, eye) for m in reg])


def block_diag(*reps: np.ndarray) -> np.ndarray:
    """Direct sum of representation matrix stacks (|G|, d_k, d_k) -> (|G|, Σd_k, Σd_k)."""
    n = reps[0].shape[0]
    dims = [r.shape[1] for r in reps]
    out = np.zeros((n, sum(dims), sum(dims)))
    start = 0
    for r, d in zip(reps, dims):
        out[:, start:start + d, start:start + d] = r
        start += d
    return out


def signed_permutation(mats: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(perm, sign), both (|G|, d), with ρ(g) e_b = sign[g, b] e_{perm[g, b]}; None if some
    ρ(g) is not a signed permutation matrix."""
    n, d, _ = mats.shape
    perm = np.abs(mats).argmax(axis=1)
    sign = np.take_along_axis(mats, perm[:, None, :], axis=1)[:, 0, :]
    rebuilt = np.zeros_like(mats)
    rebuilt[np.arange(n)[:, None], perm, np.arange(d)[None, :]] = sign
    if not (np.allclose(mats, rebuilt, atol=_TOL) and np.allclose(np.abs(sign), 1.0, atol=_TOL)):
        return None
    if not all(np.array_equal(np.sort(p), np.arange(d)) for p in perm):
        return None
    return perm, np.rint(sign)


def _orbit_layout(rows: tuple[np.ndarray, np.ndarray], cols: tuple[np.ndarray, np.ndarray]
                  ) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Orbit parametrisation of the matrices M (d0 × d1) with M = ρ0(g) M ρ1(g)ᵀ for all g,
    where `rows` = (perm, sign) of ρ0 and `cols` of ρ1.

    The group permutes the entries of M with signs; M is constant up to sign on each orbit, and
    zero on orbits holding an entry and its negative. Returns (index, sign, n, r) with
    M.flatten() = sign * θ.flatten()[index], θ ∈ R^n, sign ∈ {-1, 0, 1}, and r the longest run
    length: every aligned block of r entries of M reads an aligned block of θ with one sign (θ
    is ordered by each orbit's smallest flat position, which keeps runs along the last axis).
    """
    (p0, s0), (p1, s1) = rows, cols
    n_g, d1 = p1.shape
    img = (p0[:, :, None] * d1 + p1[:, None, :]).reshape(n_g, -1)
    sgn = (s0[:, :, None] * s1[:, None, :]).reshape(n_g, -1)
    rep = img.min(axis=0)
    hit = img == rep
    hi = np.where(hit, sgn, -2.0).max(axis=0)
    lo = np.where(hit, sgn, 2.0).min(axis=0)
    sign = np.where(hi == lo, hi, 0.0)
    index = np.zeros(rep.shape, dtype=np.int64)
    live = sign != 0
    reps, index[live] = np.unique(rep[live], return_inverse=True)
    return index, sign, len(reps), _run_length(index, sign, d1)


def _run_length(index: np.ndarray, sign: np.ndarray, d1: int) -> int:
    for r in range(d1, 1, -1):
        if d1 % r:
            continue
        idx = index.reshape(-1, r)
        sgn = sign.reshape(-1, r)
        zero = (sgn == 0).all(axis=1)
        same_sign = (sgn == sgn[:, :1]).all(axis=1)
        contiguous = (idx == idx[:, :1] + np.arange(r)).all(axis=1) & (idx[:, 0] % r == 0)
        if np.all(zero | (same_sign & contiguous)):
            return r
    return 1


class _ReynoldsLinear(nn.Module):
    """Dense fallback: W = 1/|G| Σ_g ρ_out(g) V ρ_in(g)⁻¹ (scaled at init to nn.Linear's
    size), b = U β with U an orthonormal basis of the invariant subspace of ρ_out."""

    def __init__(self, in_mats: np.ndarray, out_mats: np.ndarray, bias: bool, bound: float) -> None:
        super().__init__()
        d_out, d_in = out_mats.shape[1], in_mats.shape[1]
        as_t = lambda a: torch.as_tensor(a, dtype=torch.float32)  # noqa: E731
        self.register_buffer("left", as_t(out_mats), persistent=False)
        self.register_buffer("right", as_t(np.linalg.inv(in_mats)), persistent=False)
        self.bias = None
        if bias:
            u, s, _ = np.linalg.svd(out_mats.mean(0))
            basis = u[:, s > 0.5] if np.any(s > 0.5) else np.zeros((d_out, 1))
            self.register_buffer("basis", as_t(basis), persistent=False)
            self.bias = nn.Parameter(torch.empty(basis.shape[1]).uniform_(-bound, bound))
        self.weight = nn.Parameter(torch.empty(d_out, d_in).uniform_(-bound, bound))
        with torch.no_grad():
            norm = self.transposed_weight_and_bias()[0].norm()
            if norm > 0:
                self.weight.mul_(math.sqrt(d_out * d_in / 3.0) * bound / norm)

    def transposed_weight_and_bias(self) -> tuple[Tensor, Tensor | None]:
        w = (self.left @ self.weight @ self.right).mean(0)
        return w.t(), None if self.bias is None else self.basis @ self.bias


class EquivariantLinear(nn.Module):
    """Linear map with W ρ_in(g) = ρ_out(g) W for all g and a bias in the invariant subspace
    of ρ_out, exact by construction.

    For signed-permutation reps the free parameters are `weight_theta` (one entry per orbit of
    weight entries, stored for W or Wᵀ, whichever gathers in longer runs) and `bias_theta`;
    otherwise the dense fallback `dense` holds them. Every weight and bias entry is initialised
    with nn.Linear's distribution U(±1/√in_features), so for isotropic inputs the output
    variance matches a plain nn.Linear. The trainable tensors are the ordinary `parameters()`;
    `expand()` returns the materialised (weight, bias).
    """

    def __init__(self, in_rep: RepLike, out_rep: RepLike, bias: bool = True) -> None:
        super().__init__()
        if isinstance(in_rep, Representation) and isinstance(out_rep, Representation) \
                and in_rep.group != out_rep.group:
            raise ValueError(f"representations of different groups: {in_rep.group.name} "
                             f"and {out_rep.group.name}")
        in_mats, out_mats = rep_matrices(in_rep), rep_matrices(out_rep)
        if in_mats.shape[0] != out_mats.shape[0]:
            raise ValueError(f"representations of groups of different orders: "
                             f"{in_mats.shape[0]} and {out_mats.shape[0]}")
        self.in_features, self.out_features = in_mats.shape[1], out_mats.shape[1]
        self.has_bias = bias
        bound = 1.0 / math.sqrt(self.in_features)
        sp_in, sp_out = signed_permutation(in_mats), signed_permutation(out_mats)
        self.permutation = sp_in is not None and sp_out is not None
        if not self.permutation:
            self.dense = _ReynoldsLinear(in_mats, out_mats, bias, bound)
            return
        transposed, direct = _orbit_layout(sp_in, sp_out), _orbit_layout(sp_out, sp_in)
        self.transposed = transposed[3] >= direct[3]
        self._register_orbits("weight", transposed if self.transposed else direct, bound)
        if bias:
            n_g = in_mats.shape[0]
            trivial = (np.zeros((n_g, 1), dtype=np.int64), np.ones((n_g, 1)))
            self._register_orbits("bias", _orbit_layout(trivial, sp_out), bound)

    def _register_orbits(self, name: str, layout: tuple[np.ndarray, np.ndarray, int, int],
                         bound: float) -> None:
        """θ (rows of the run length) and the signed selection matrix S with M = S θ: row i of
        M (one run) is sign_i · θ[row_i]. S has one ±1 (or 0) per row and is small (runs × θ rows,
        at most a few thousand entries here), so a matmul builds M and its gradient faster than
        an index_select with its scatter-add backward."""
        index, sign, n, r = layout
        theta = torch.empty(max(n // r, 1), r).uniform_(-bound, bound)
        self.register_parameter(f"{name}_theta", nn.Parameter(theta))
        rows, signs = index[::r] // r, sign[::r]
        select = np.zeros((len(rows), theta.shape[0]), dtype=np.float32)
        select[np.arange(len(rows)), rows] = signs
        self.register_buffer(f"{name}_select", torch.as_tensor(select), persistent=False)

    def _transposed_weight_and_bias(self) -> tuple[Tensor, Tensor | None]:
        if not self.permutation:
            return self.dense.transposed_weight_and_bias()
        # The hot path: read the registries directly, nn.Module.__getattr__ costs more than
        # the gathers at these sizes. (Reading them at every call keeps torch.func /
        # tensordict parameter swapping working.)
        params, buffers = self._parameters, self._buffers
        w = buffers["weight_select"].mm(params["weight_theta"])
        if self.transposed:
            wt = w.view(self.in_features, self.out_features)
        else:
            wt = w.view(self.out_features, self.in_features).t()
        if not self.has_bias:
            return wt, None
        return wt, buffers["bias_select"].mm(params["bias_theta"]).view(-1)

    def expand(self) -> tuple[Tensor, Tensor | None]:
        """The materialised weight (out_features, in_features) and bias (out_features,) or None."""
        wt, b = self._transposed_weight_and_bias()
        return wt.t(), b

    def forward(self, x: Tensor) -> Tensor:
        wt, b = self._transposed_weight_and_bias()
        if x.dim() == 2 and b is not None:
            return torch.addmm(b, x, wt)  # what F.linear does, minus two transpose nodes
        return F.linear(x, wt.t(), b)

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}, " \
               f"bias={self.has_bias}"


class RegularLinear(nn.Module):
    """Equivariant linear map between copies of the regular representation (the element-major
    layout of `regular_matrices`), for groups whose irreps are all 1-dimensional (C1, C2, K4).

    In the Fourier basis Q of the regular representation (x̂ = Q⁻¹ x per channel) the map is
    block diagonal: one in_copies × out_copies block per character, so it costs |G| times fewer
    multiply-adds than the dense matrix and needs no weight materialisation. Parameters:
    `weight` (|G|, in_copies, out_copies), `bias` (out_copies,) shared by all elements.
    Entries of the equivalent dense W have nn.Linear's variance 1/(3·in_features) at init.
    """

    def __init__(self, group: Group, in_copies: int, out_copies: int, bias: bool = True) -> None:
        super().__init__()
        if not fourier_diagonal(group):
            raise ValueError(f"{group.name} has irreps of dimension > 1; use EquivariantLinear")
        n = group.order()
        self.in_features, self.out_features = n * in_copies, n * out_copies
        q = group.regular_representation.change_of_basis  # ρ_reg(g) = Q diag(χ(g)) Q⁻¹
        self.register_buffer("q", torch.as_tensor(q, dtype=torch.float32), persistent=False)
        self.register_buffer("q_inv", torch.as_tensor(np.linalg.inv(q), dtype=torch.float32),
                             persistent=False)
        # A bias constant over the elements lives in the trivial Fourier component only:
        # b̂ = bias_basis · b, with bias_basis (|G|, 1, 1) zero except 1/Q[0, trivial] there.
        trivial = int(np.argmax(np.abs(q.sum(axis=0))))
        bias_basis = torch.zeros(n, 1, 1)
        bias_basis[trivial] = 1.0 / float(q[0, trivial])
        self.register_buffer("bias_basis", bias_basis, persistent=False)
        bound = 1.0 / math.sqrt(self.in_features)
        w_bound = bound * math.sqrt(n)  # dense W entries average |G| Fourier entries
        self.weight = nn.Parameter(
            torch.empty(n, in_copies, out_copies).uniform_(-w_bound, w_bound))
        self.bias = nn.Parameter(torch.empty(out_copies).uniform_(-bound, bound)) if bias else None

    def forward(self, x: Tensor) -> Tensor:
        buffers, params = self._buffers, self._parameters
        q, q_inv, w, b = buffers["q"], buffers["q_inv"], params["weight"], params["bias"]
        n_g, c_in, c_out = w.shape
        n = x.numel() // self.in_features
        xh = q_inv.mm(x.reshape(n, n_g, c_in).transpose(0, 1).reshape(n_g, n * c_in))
        if b is None:
            yh = torch.bmm(xh.view(n_g, n, c_in), w)
        else:  # broadcast add of the bias's Fourier image (no in-place add on a slice)
            yh = torch.baddbmm(buffers["bias_basis"] * b, xh.view(n_g, n, c_in), w)
        y = q.mm(yh.view(n_g, n * c_out)).view(n_g, n, c_out).transpose(0, 1)
        return y.reshape(*x.shape[:-1], self.out_features)

    def expand(self) -> tuple[Tensor, Tensor | None]:
        """The equivalent dense weight (out_features, in_features) and bias (out_features,)."""
        w = torch.einsum("gk,kh,kji->gihj", self.q, self.q_inv, self.weight)
        return w.reshape(self.out_features, self.in_features), \
            None if self.bias is None else self.bias.repeat(self.q.shape[0])

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}, " \
               f"bias={self.bias is not None}"


def fourier_diagonal(group: Group) -> bool:
    """Whether every irrep of `group` is 1-dimensional, i.e. the change of basis of its regular
    representation diagonalises it (then `RegularLinear` applies)."""
    return all(irrep.size == 1 for irrep in group.irreps()) and \
        len(group.irreps()) == group.order()


def common_group(*reps: Representation) -> Group:
    """The group all `reps` belong to (ValueError if they differ)."""
    group = reps[0].group
    for rep in reps[1:]:
        if rep.group != group:
            raise ValueError(f"representations of different groups: {group.name} and "
                             f"{rep.group.name}")
    return group


def equivariant_mlp(in_rep: RepLike, out_rep: RepLike, group: Group,
                    hidden: Sequence[int], norm: str = "none") -> nn.Sequential:
    """ρ_in → ρ_out equivariant MLP whose hidden layers are copies of the regular representation
    of `group` (ReLU is pointwise, so it commutes with their permutations): EquivariantLinear
    layers, RegularLinear between hidden layers where it applies. ``norm``: `hidden_norm` before each
    ReLU (LayerNorm, or BatchRenorm with one block per group element: both commute with the
    permutations). ValueError if a width is not divisible by |G|."""
    order = group.order()
    for width in hidden:
        if width % order:
            raise ValueError(f"hidden width {width} is not divisible by the group order {order} "
                             f"of {group.name} (hidden features are copies of its regular "
                             f"representation)")
    copies = [width // order for width in hidden]
    reps = [in_rep, *(regular_matrices(group, c) for c in copies), out_rep]
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(reps[:-1], reps[1:])):
        if i:
            layers += hidden_norm(norm, hidden[i - 1], order)
            layers.append(nn.ReLU())
        if 0 < i < len(copies) and fourier_diagonal(group):
            layers.append(RegularLinear(group, copies[i - 1], copies[i]))
        else:
            layers.append(EquivariantLinear(a, b))
    return nn.Sequential(*layers)
