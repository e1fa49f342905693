"""Equivariance, invariance, export and freshness tests of symslip.nets."""
from __future__ import annotations

import copy
import itertools

import escnn.group as eg
import numpy as np
import pytest
import torch
from escnn.group import DirectProductGroup, Group, Representation
from torch import nn

from symslip.nets import (EquivariantActor, EquivariantLinear, InvariantCritic, MLPActor, MLPCritic,
                          RegularLinear, block_diag, equivariant_mlp, export, regular_matrices,
                          rep_matrices, signed_permutation)

TOL = 1e-5
_names = itertools.count()


# --- test representations (the real ones come from symslip.groups) -------------------------

def signed_perm_matrix(perm: list[int], sign: list[float]) -> np.ndarray:
    """M with (M q)[perm[i]] = sign[i] q[i]."""
    m = np.zeros((len(perm), len(perm)))
    m[perm, np.arange(len(perm))] = sign
    return m


def _element_matrix(group: Group, g, generators: list[np.ndarray]) -> np.ndarray:
    if group.order() == 1:
        return np.eye(len(generators[0]))
    powers = g.to("[int | int]") if isinstance(group, DirectProductGroup) else (g.to("int"),)
    m = np.eye(generators[0].shape[0])
    for gen, k in zip(generators, powers):
        m = m @ np.linalg.matrix_power(gen, k)
    return m


def make_rep(group: Group, generators: list[np.ndarray]) -> Representation:
    """escnn representation whose matrices are the products of the given commuting, symmetric
    involutions (one per cyclic factor of `group`), decomposed exactly into irreps."""
    mats = {g: _element_matrix(group, g, generators) for g in group.elements}
    bases, irreps = [], []
    for irrep in group.irreps():
        proj = sum(irrep(g)[0, 0] * m for g, m in mats.items()) / group.order()
        vals, vecs = np.linalg.eigh(proj)
        basis = vecs[:, vals > 0.5]
        bases.append(basis)
        irreps += [irrep.id] * basis.shape[1]
    rep = Representation(group, f"test_rep_{next(_names)}", irreps, np.hstack(bases))
    for g, m in mats.items():
        assert np.allclose(rep(g), m, atol=1e-9)
    return rep


def _blocks(*blocks: np.ndarray) -> np.ndarray:
    return block_diag(*(b[None] for b in blocks))[0]


def bolt_reps() -> tuple[Representation, Representation, Representation]:
    """C2 (sagittal) reps of a Bolt-like robot: obs (dim 30), action, std."""
    group = eg.cyclic_group(2)
    joints = signed_perm_matrix([3, 4, 5, 0, 1, 2], [-1, 1, 1, -1, 1, 1])
    d = np.diag
    obs = _blocks(d([1, -1, 1]), d([-1, 1, -1]), d([1]),  # l, k, z_G
                  d([1, -1, 1]), d([-1, 1, -1]),  # base rotation columns
                  joints, joints,  # q, q_dot
                  d([1, 1, 1]),  # cos φ, sin φ, ẋ_des - ẋ_G
                  signed_perm_matrix([1, 0], [1, 1]))  # foot contacts
    return (make_rep(group, [obs]), make_rep(group, [joints]), make_rep(group, [np.abs(joints)]))


def solo_reps() -> tuple[Representation, Representation, Representation]:
    """K4 (sagittal × transversal) reps of a Solo-8-like robot: obs (dim 36), action, std."""
    group = eg.direct_product(eg.cyclic_group(2), eg.cyclic_group(2))
    sag_j = signed_perm_matrix([2, 3, 0, 1, 6, 7, 4, 5], [1] * 8)
    tra_j = signed_perm_matrix([4, 5, 6, 7, 0, 1, 2, 3], [-1] * 8)
    d = np.diag
    sag = _blocks(d([1, -1, 1]), d([-1, 1, -1]), d([1]), d([1, -1, 1]), d([-1, 1, -1]),
                  sag_j, sag_j, d([1, 1, 1]), signed_perm_matrix([1, 0, 3, 2], [1] * 4))
    tra = _blocks(d([-1, 1, 1]), d([1, -1, -1]), d([1]), d([1, -1, -1]), d([-1, 1, 1]),
                  tra_j, tra_j, d([1, 1, -1]), signed_perm_matrix([2, 3, 0, 1], [1] * 4))
    return (make_rep(group, [sag, tra]), make_rep(group, [sag_j, tra_j]),
            make_rep(group, [np.abs(sag_j), np.abs(tra_j)]))


REPS = {"C2": bolt_reps, "K4": solo_reps}


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Small matmuls: a second intra-op thread only waits on a shared core."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module", params=list(REPS))
def reps(request) -> dict:
    obs, act, std = REPS[request.param]()
    t = lambda r: torch.tensor(rep_matrices(r), dtype=torch.float32)  # noqa: E731
    return {"obs_rep": obs, "act_rep": act, "std_rep": std,
            "S": t(obs), "A": t(act), "P": t(std), "order": obs.group.order()}


def _act(m: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    return x @ m.T


# --- helpers ----------------------------------------------------------------------------------

def actor_errors(actor: nn.Module, r: dict, obs: torch.Tensor) -> tuple[float, float]:
    """Max over g of the mean and log_std equivariance errors."""
    mean, log_std = actor(obs)
    e_mean = e_std = 0.0
    for S, A, P in zip(r["S"], r["A"], r["P"]):
        m_g, l_g = actor(_act(S, obs))
        e_mean = max(e_mean, float((m_g - _act(A, mean)).abs().max().detach()))
        e_std = max(e_std, float((l_g.exp() - _act(P, log_std.exp())).abs().max().detach()))
    return e_mean, e_std


def critic_error(critic: nn.Module, r: dict, obs: torch.Tensor, act: torch.Tensor) -> float:
    q = critic(obs, act)
    return max(float((critic(_act(S, obs), _act(A, act)) - q).abs().max().detach())
               for S, A in zip(r["S"], r["A"]))


def data(r: dict, n: int = 64, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    return (torch.randn(n, r["S"].shape[1], generator=gen),
            torch.rand(n, r["A"].shape[1], generator=gen) * 2 - 1)


def train_steps(actor: nn.Module, critic: nn.Module, obs: torch.Tensor, act: torch.Tensor,
                steps: int = 5) -> None:
    opt = torch.optim.Adam([*actor.parameters(), *critic.parameters()], lr=1e-2)
    gen = torch.Generator().manual_seed(1)
    t_mean, t_log_std = torch.randn(2, *act.shape, generator=gen)
    t_q = torch.randn(len(obs), generator=gen)
    for _ in range(steps):
        mean, log_std = actor(obs)
        loss = ((mean - t_mean) ** 2).mean() + ((log_std - t_log_std) ** 2).mean() \
            + ((critic(obs, act) - t_q) ** 2).mean() + critic(obs, mean.tanh()).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()


# --- tests ------------------------------------------------------------------------------------

def test_helper_reps_are_signed_permutations(reps):
    for key in ("obs_rep", "act_rep", "std_rep"):
        assert signed_permutation(rep_matrices(reps[key])) is not None
    assert reps["S"].shape[1] in (30, 36)


def test_actor_and_critic_symmetry_at_init_and_after_training(reps):
    torch.manual_seed(0)
    actor = EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"])
    critic = InvariantCritic(reps["obs_rep"], reps["act_rep"])
    obs, act = data(reps)
    before = [p.detach().clone() for p in actor.parameters()]
    for trained in (False, True):
        if trained:
            train_steps(actor, critic, obs, act)
            assert all((p - b).abs().max() > 1e-4 for p, b in zip(actor.parameters(), before))
        for grad in (False, True):  # the no-grad path gathers with in-place signs
            with torch.set_grad_enabled(grad):
                e_mean, e_std = actor_errors(actor, reps, obs)
                assert e_mean < TOL and e_std < TOL, (trained, grad, e_mean, e_std)
                assert critic_error(critic, reps, obs, act) < TOL
        mean, log_std = actor(obs)
        assert mean.std(0).min() > 1e-3 and log_std.std(0).min() > 1e-3
        assert critic(obs, act).std() > 1e-3



def test_layer_norm_critic_stays_invariant_and_exports(reps):
    """LayerNorm (no affine) on the regular-representation hidden features keeps the critic invariant."""
    torch.manual_seed(0)
    obs, act = data(reps)
    critic = InvariantCritic(reps["obs_rep"], reps["act_rep"], norm="layer")
    assert sum(isinstance(m, nn.LayerNorm) for m in critic.modules()) == 2
    train_steps(EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"]), critic, obs, act, steps=3)
    assert critic_error(critic, reps, obs, act) < TOL
    plain = MLPCritic(reps["S"].shape[1], reps["A"].shape[1], norm="layer")
    assert critic_error(plain, reps, obs, act) > 1e-2
    for net in (critic, plain):
        with torch.no_grad():
            assert (export(net)(obs, act) - net(obs, act)).abs().max() < 1e-5

def test_batch_renorm_follows_its_formula():
    """BatchRenorm: batch normalisation during warm-up; then (x − μ_B)/σ_B · r + d with r, d clipped
    and without gradient; running statistics by momentum; evaluation from them; statistics pooled
    over the blocks; a stacked layer is its members side by side."""
    from symslip.nets import BatchRenorm

    torch.manual_seed(0)
    x = 8.0 + 2.0 * torch.randn(50, 6)
    brn = BatchRenorm(6, warmup=1, eps=1e-3)
    with torch.no_grad():
        brn.weight.uniform_(0.5, 1.5), brn.bias.uniform_(-1, 1)
    mean, var = x.mean(0), x.var(0, unbiased=False)
    affine = lambda z: z * brn.weight + brn.bias  # noqa: E731
    assert (brn(x) - affine((x - mean) / (var + 1e-3).sqrt())).abs().max() < 1e-5  # warm-up: BatchNorm
    assert torch.allclose(brn.running_mean, 0.01 * mean) and torch.allclose(brn.running_var, 0.99 + 0.01 * var)
    # after warm-up: running mean 0.01·μ, so d = (μ_B − μ)/σ is far beyond d_max = 5 and r = σ_B/σ > 1
    rm, rstd = brn.running_mean.clone(), (brn.running_var + 1e-3).sqrt()
    x.requires_grad_(True)
    y = brn(x)
    r = ((var + 1e-3).sqrt() / rstd).clamp(1 / 3, 3)
    d = ((mean - rm) / rstd).clamp(-5, 5)
    assert (d == 5).all() and (r > 1).all()
    assert (y - affine((x - mean) / (var + 1e-3).sqrt() * r + d)).abs().max() < 1e-4
    y.sum().backward()  # r and d carry no gradient: Σ_b ∂y/∂x_b = 0 as for batch normalisation
    assert x.grad.sum(0).abs().max() < 1e-4
    brn.eval()
    with torch.no_grad():
        z = torch.randn(4, 6)
        assert (brn(z) - affine((z - brn.running_mean) / (brn.running_var + 1e-3).sqrt())).abs().max() < 1e-6
    # blocks: channel c's statistics over the batch and every block
    blocked = BatchRenorm(3, blocks=2)
    xb = torch.randn(40, 6)
    pooled = xb.view(40, 2, 3)
    want = (pooled - pooled.mean((0, 1))) / (pooled.var((0, 1), unbiased=False) + 1e-3).sqrt()
    assert (blocked(xb) - want.reshape(40, 6)).abs().max() < 1e-5
    members = [BatchRenorm(3, blocks=2, warmup=0) for _ in range(2)]  # renormalised from the first batch
    stacked = BatchRenorm.stack(members)
    xs = torch.randn(2, 40, 6)
    assert (stacked(xs) - torch.stack([m(xi) for m, xi in zip(members, xs)])).abs().max() < 1e-5
    assert torch.allclose(stacked.running_mean, torch.stack([m.running_mean for m in members]))
    with pytest.raises(ValueError, match="BatchRenorm of 6 features x 2 members got input of shape"):
        stacked(torch.randn(40, 6))


def test_batch_renorm_critic_stays_invariant_in_training_and_evaluation(reps):
    """CrossQ's batch-renormalised critic: statistics per regular-representation channel pooled over
    the group's copies keep it exactly invariant, both on batch statistics (training, where a mirrored
    sample leaves the batch's statistics unchanged) and on running ones (evaluation, past warm-up);
    a per-feature BatchRenorm of a plain MLP is not invariant."""
    from symslip.nets import BatchRenorm

    torch.manual_seed(0)
    obs, act = data(reps)
    critic = InvariantCritic(reps["obs_rep"], reps["act_rep"], norm="batch_renorm")
    layers = [m for m in critic.modules() if isinstance(m, BatchRenorm)]
    assert len(layers) == 2 and all(m.blocks == reps["obs_rep"].group.order() for m in layers)
    for m in layers:
        m.warmup = 2
    train_steps(EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"]), critic, obs, act, steps=5)
    assert all(m.batches > m.warmup and m.running_mean.abs().max() > 1e-3 for m in layers)
    n = len(obs)  # one training call (each moves the running statistics): the batch beside its images
    for S, A in zip(reps["S"][1:], reps["A"][1:]):
        q = critic(torch.cat([obs, _act(S, obs)]), torch.cat([act, _act(A, act)]))
        assert (q[:n] - q[n:]).abs().max() < TOL
        half = critic(torch.cat([obs[:n // 2], _act(S, obs[n // 2:])]), torch.cat([act[:n // 2], _act(A, act[n // 2:])]))
        assert (half - critic(obs, act)).abs().max() > 0  # the statistics moved between the calls ...
        mixed = critic(torch.cat([obs, obs[:n // 2], _act(S, obs[n // 2:])]),
                       torch.cat([act, act[:n // 2], _act(A, act[n // 2:])]))
        assert (mixed[:n] - mixed[n:]).abs().max() < TOL  # ... but not with a mirrored sample in one batch
    critic.eval()
    assert critic_error(critic, reps, obs, act) < TOL
    with torch.no_grad():
        assert (export(critic)(obs, act) - critic(obs, act)).abs().max() < 1e-5
    plain = MLPCritic(reps["S"].shape[1], reps["A"].shape[1], norm="batch_renorm")
    assert critic_error(plain, reps, obs, act) > 1e-2


def test_plain_mlp_violates_symmetry(reps):
    torch.manual_seed(0)
    obs_dim, act_dim = reps["S"].shape[1], reps["A"].shape[1]
    obs, act = data(reps)
    e_mean, e_std = actor_errors(MLPActor(obs_dim, act_dim), reps, obs)
    assert e_mean > 1e-2 and e_std > 1e-2
    assert critic_error(MLPCritic(obs_dim, act_dim), reps, obs, act) > 1e-2


def test_export_matches(reps):
    torch.manual_seed(0)
    obs_dim, act_dim = reps["S"].shape[1], reps["A"].shape[1]
    obs, act = data(reps)
    actor = EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"])
    critic = InvariantCritic(reps["obs_rep"], reps["act_rep"])
    train_steps(actor, critic, obs, act, steps=2)
    for net in (actor, critic, MLPActor(obs_dim, act_dim), MLPCritic(obs_dim, act_dim)):
        plain = export(net)
        assert isinstance(plain, (MLPActor, MLPCritic))
        assert {type(m) for m in plain.modules()} <= {MLPActor, MLPCritic, nn.Sequential,
                                                      nn.Linear, nn.ReLU}
        args = (obs,) if isinstance(plain, MLPActor) else (obs, act)
        with torch.no_grad():
            out, ref = plain(*args), net(*args)
            for o, r in zip(out if isinstance(out, tuple) else (out,),
                            ref if isinstance(ref, tuple) else (ref,)):
                assert (o - r).abs().max() < 1e-6
            next(net.parameters()).add_(1.0)  # the export is a copy, not a view
            assert not torch.equal(plain.net[0].weight, export(net).net[0].weight)


@pytest.mark.parametrize("style", ["lerp_", "data.lerp_"])
def test_polyak_target_is_fresh(reps, style):
    torch.manual_seed(0)
    critic = InvariantCritic(reps["obs_rep"], reps["act_rep"])
    target = copy.deepcopy(critic)
    obs, act = data(reps)
    train_steps(EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"]),
                critic, obs, act, steps=3)
    with torch.no_grad():
        for _ in range(2):
            old = target(obs, act)
            for tp, p in zip(target.parameters(), critic.parameters()):
                if style == "lerp_":
                    tp.lerp_(p, 0.5)
                else:
                    tp.data.lerp_(p.data, 0.5)  # bypasses version counters (torchrl SoftUpdate)
            new = target(obs, act)
            assert (new - old).abs().max() > 1e-4
            assert (new - export(target)(obs, act)).abs().max() < 1e-6
    assert critic_error(target, reps, obs, act) < TOL


def test_width_not_divisible_raises(reps):
    bad = 255 if reps["order"] == 2 else 250
    with pytest.raises(ValueError, match="not divisible by the group order"):
        EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"], hidden=(256, bad))
    with pytest.raises(ValueError, match="not divisible by the group order"):
        InvariantCritic(reps["obs_rep"], reps["act_rep"], hidden=(bad, 256))


def _hom_dim(a: np.ndarray, b: np.ndarray) -> int:
    """dim Hom_G(ρ_a, ρ_b) from characters."""
    return int(round(np.mean([np.trace(x) * np.trace(y) for x, y in zip(a, b)])))


def test_linear_is_complete_exact_and_linear_like(reps):
    """Between any two of the reps: exactly dim Hom_G free parameters, exact equivariance, and
    nn.Linear's output variance for isotropic inputs."""
    torch.manual_seed(0)
    group = reps["obs_rep"].group
    s, a = rep_matrices(reps["obs_rep"]), rep_matrices(reps["act_rep"])
    reg = regular_matrices(group, 64 // reps["order"])
    for m_in, m_out in [(s, a), (s, reg), (reg, reg), (reg, a), (a, s)]:
        layer = EquivariantLinear(m_in, m_out)
        w, b = layer.expand()
        assert layer.weight_theta.numel() == _hom_dim(m_in, m_out)
        t_in, t_out = (torch.tensor(m, dtype=torch.float32) for m in (m_in, m_out))
        x = torch.randn(4096, m_in.shape[1])
        y = layer(x)
        for gi, go in zip(t_in, t_out):
            assert (w @ gi - go @ w).abs().max() == 0
            assert (go @ b - b).abs().max() == 0
            assert (layer(_act(gi, x)) - _act(go, y)).abs().max() < TOL
        ref = nn.Linear(m_in.shape[1], m_out.shape[1], bias=False)(x)
        ratio = float(((y - b).pow(2).mean() / ref.pow(2).mean()).detach())
        assert 0.6 < ratio < 1.6, ratio


def test_dense_fallback_for_non_permutation_reps(reps):
    torch.manual_seed(0)
    s = rep_matrices(reps["obs_rep"])
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=s.shape[1:]))
    rotated = np.einsum("ij,gjk,lk->gil", q, s, q)
    assert signed_permutation(rotated) is None
    reg = regular_matrices(reps["obs_rep"].group, 8)
    t_rot, t_reg = (torch.tensor(m, dtype=torch.float32) for m in (rotated, reg))
    for m_in, m_out, t_in, t_out in [(rotated, reg, t_rot, t_reg), (reg, rotated, t_reg, t_rot)]:
        layer = EquivariantLinear(m_in, m_out)
        x = torch.randn(64, m_in.shape[1])
        y = layer(x)
        assert y.std(0).min() > 1e-3
        for gi, go in zip(t_in, t_out):
            assert (layer(_act(gi, x)) - _act(go, y)).abs().max() < TOL


def test_trivial_group():
    group = eg.cyclic_group(1)
    obs, act = (make_rep(group, [np.eye(n)]) for n in (5, 3))
    actor, critic = EquivariantActor(obs, act, act, hidden=(32, 32)), InvariantCritic(obs, act)
    x = torch.randn(8, 5)
    mean, log_std = actor(x)
    assert mean.shape == log_std.shape == (8, 3) and critic(x, mean).shape == (8,)
    assert (export(actor)(x)[0] - mean).abs().max() < 1e-6


def test_batch_dims_state_dict_and_torch_func(reps):
    """Any leading batch dims; state_dict round trip; torch.func ensembles (as torchrl's SAC
    loss vmaps its critics) see the swapped-in parameters."""
    torch.manual_seed(0)
    actor = EquivariantActor(reps["obs_rep"], reps["act_rep"], reps["std_rep"])
    critics = [InvariantCritic(reps["obs_rep"], reps["act_rep"]) for _ in range(2)]
    obs, act = data(reps, n=12)
    with torch.no_grad():
        mean, _ = actor(obs)
        assert torch.allclose(actor(obs.view(3, 4, -1))[0], mean.view(3, 4, -1), atol=1e-6)
        assert torch.allclose(actor(obs[0])[0], mean[0], atol=1e-6)
        q = critics[0](obs, act)
        assert torch.allclose(critics[0](obs.view(3, 4, -1), act.view(3, 4, -1)), q.view(3, 4))
        fresh = InvariantCritic(reps["obs_rep"], reps["act_rep"])
        fresh.load_state_dict(critics[0].state_dict())
        assert torch.equal(fresh(obs, act), q)
    params, buffers = torch.func.stack_module_state(critics)
    base = copy.deepcopy(critics[0]).to("meta")
    qs = torch.func.vmap(lambda p, b: torch.func.functional_call(base, (p, b), (obs, act)))(
        params, buffers)
    for q_i, critic in zip(qs, critics):
        assert (q_i - critic(obs, act)).abs().max() < 1e-6


def test_regular_linear_fourier_path(reps):
    """RegularLinear (hidden → hidden for C2, K4) is complete, exact, linear-like, and equals its
    dense expansion; groups with 2-dimensional irreps fall back to gathers."""
    torch.manual_seed(0)
    group = reps["obs_rep"].group
    c_in, c_out = 48 // reps["order"], 64 // reps["order"]
    m_in, m_out = regular_matrices(group, c_in), regular_matrices(group, c_out)
    layer = RegularLinear(group, c_in, c_out)
    assert sum(p.numel() for p in layer.parameters()) == _hom_dim(m_in, m_out) + c_out
    w, b = layer.expand()
    x = torch.randn(2, 2048, m_in.shape[1])
    y = layer(x)
    assert (y - nn.functional.linear(x, w, b)).abs().max() < 1e-5
    for gi, go in zip(*(torch.tensor(m, dtype=torch.float32) for m in (m_in, m_out))):
        assert (w @ gi - go @ w).abs().max() < 1e-6 and torch.equal(go @ b, b)
        assert (layer(_act(gi, x)) - _act(go, y)).abs().max() < TOL
    ref = nn.Linear(m_in.shape[1], m_out.shape[1], bias=False)(x)
    assert 0.6 < float(((y - b).pow(2).mean() / ref.pow(2).mean()).detach()) < 1.6
    assert isinstance(equivariant_mlp(m_in, m_out, group, (64, 64))[2], RegularLinear)

    c3 = eg.cyclic_group(3)
    reg3 = regular_matrices(c3, 2)
    with pytest.raises(ValueError, match="irreps of dimension > 1"):
        RegularLinear(c3, 2, 2)
    net = equivariant_mlp(reg3, reg3, c3, (12, 12))
    assert all(isinstance(m, (EquivariantLinear, nn.ReLU)) for m in net)
    x = torch.randn(16, 6)
    for g in torch.tensor(reg3, dtype=torch.float32):
        assert (net(_act(g, x)) - _act(g, net(x))).abs().max() < TOL


@pytest.mark.parametrize("kind", ["invariant", "invariant+ln", "invariant+brn", "mlp+ln", "mlp+brn", "fallback"])
def test_critic_ensemble_equals_its_members(reps, kind):
    """CriticEnsemble: one batched call gives every member's Q and parameter gradients (to 1e-5),
    stays invariant for invariant members after Adam steps on the stacked tensors, and converts to
    and from the members' state dicts exactly. 'fallback': layers without a stacked form (the dense
    Reynolds EquivariantLinear of non-permutation reps) are kept per member."""
    from symslip.nets import QCritic
    from symslip.nets.ensemble import CriticEnsemble, StackedMembers

    torch.manual_seed(0)
    obs_dim, act_dim = reps["S"].shape[1], reps["A"].shape[1]
    group = reps["obs_rep"].group
    in_mats = block_diag(rep_matrices(reps["obs_rep"]), rep_matrices(reps["act_rep"]))
    trivial = np.ones((group.order(), 1, 1))
    if kind == "fallback":  # the same invariance, seen in a rotated (non-permutation) basis of the input
        rot, _ = np.linalg.qr(np.random.default_rng(0).normal(size=in_mats.shape[1:]))
        rotated = np.einsum("ij,gjk,lk->gil", rot, in_mats, rot)
        make = lambda: QCritic(equivariant_mlp(rotated, trivial, group, (32, 32)), obs_dim, act_dim, (32, 32))  # noqa: E731
    elif kind.startswith("invariant"):
        norm = {"invariant": "none", "invariant+ln": "layer", "invariant+brn": "batch_renorm"}[kind]
        make = lambda: InvariantCritic(reps["obs_rep"], reps["act_rep"], (32, 32), norm=norm)  # noqa: E731
    else:
        norm = {"mlp+ln": "layer", "mlp+brn": "batch_renorm"}[kind]
        make = lambda: MLPCritic(obs_dim, act_dim, (32, 32), norm=norm)  # noqa: E731
    members = [make() for _ in range(2)]
    ensemble = CriticEnsemble(members)
    assert (kind == "fallback") == any(isinstance(m, StackedMembers) for m in ensemble.net)
    obs, act = data(reps)
    q = ensemble(obs, act)
    assert q.shape == (2, len(obs))
    q_members = torch.stack([m(obs, act) for m in members])  # one call each, as the ensemble's
    assert (q - q_members).abs().max() < 1e-5
    target = torch.randn(len(obs))
    ((q - target) ** 2).mean(-1).sum().backward()
    ((q_members - target) ** 2).mean(-1).sum().backward()
    grads = ensemble.unstack_state_dicts({n: p.grad for n, p in ensemble.named_parameters()})
    for member, grad in zip(members, grads):
        for name, p in member.named_parameters():
            assert (p.grad - grad[name]).abs().max() < 1e-5, name
    # state dicts: exact round trip, and unstack() rebuilds independent members
    states = ensemble.unstack_state_dicts()
    for member, state in zip(members, states):
        assert state.keys() == member.state_dict().keys()
        params = dict(member.named_parameters())  # BatchRenorm's running statistics: one update each, to round-off
        assert all(torch.equal(state[k], v) if k in params else torch.allclose(state[k], v, atol=1e-6)
                   for k, v in member.state_dict().items())
    assert all(torch.equal(a, b) for a, b in zip(ensemble.stack_state_dicts(states).values(),
                                                 ensemble.state_dict().values()))
    rebuilt = ensemble.unstack()
    with torch.no_grad():
        assert all(torch.equal(r(obs, act), m(obs, act)) for r, m in zip(rebuilt, members))
        next(rebuilt[0].parameters()).add_(1.0)
        assert torch.equal(ensemble(obs, act), q.detach())
    if not kind.startswith("mlp"):  # invariance survives steps on the stacked parameters
        opt = torch.optim.Adam(ensemble.parameters(), lr=1e-2, fused=True)
        for _ in range(3):
            opt.zero_grad()
            ((ensemble(obs, act) - target) ** 2).mean().backward()
            opt.step()
        if kind == "fallback":
            x = torch.cat([obs, act], -1) @ torch.tensor(rot.T, dtype=torch.float32)
            obs_r, act_r = x[:, :obs_dim], x[:, obs_dim:]
            q_r = ensemble(obs_r, act_r)
            for g in torch.tensor(rotated, dtype=torch.float32):
                xg = _act(g, x)
                assert (ensemble(xg[:, :obs_dim], xg[:, obs_dim:]) - q_r).abs().max() < TOL
        else:
            q = ensemble(obs, act)
            for S, A in zip(reps["S"], reps["A"]):
                assert (ensemble(_act(S, obs), _act(A, act)) - q).abs().max() < TOL
