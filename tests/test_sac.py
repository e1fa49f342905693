"""Symmetric SAC: distribution, symmetry pieces, update, training, exact resume, bad input."""
import copy
import csv
import dataclasses
import json
import math
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from symslip import load_robot, robot_symmetry
from symslip.analysis.evaluate import TEST_SEED, evaluate, random_policy_lengths
from symslip.cli import main as cli
from symslip.nets import EquivariantActor, MLPActor
from symslip.sac import (EVAL_SEED, Augment, CheckpointError, SACAgent, SACConfig, SymmetryLoss, Trainer,
                         TrainingDiverged, episode_seed, latest_checkpoint, load_checkpoint, make_networks,
                         parse_symmetry, sac_update, simultaneous_sac_update, symmetry_error, train)
from symslip.sac import provenance
from symslip.sac.update import TwoThreads, tanh_normal_sample

torch.set_num_threads(1)


@pytest.fixture(scope="module", params=["bolt", "solo"])
def sym(request):
    return robot_symmetry(load_robot(request.param))


class ToySymmetricEnv(gym.Env):
    """s' = A s + B a + noise, truly symmetric: A ρ_S(g) = ρ_S(g) A and B ρ_A(g) = ρ_S(g) B.

    The range of B is unstable (×1.05 per step), the rest decays; the episode ends when |s| > 2,
    so random actions die within tens of steps and a stabilising policy survives.
    Carries a robot's real :class:`Symmetry` and the info keys of the symslip envs.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, robot="bolt", nan_at_step=None, render_mode=None):
        self.robot, self.render_mode, self.nan_at_step, self.dt = load_robot(robot), render_mode, nan_at_step, 0.005
        self.symmetry = sym = robot_symmetry(self.robot)
        n, m = sym.obs_layout.size, sym.action_layout.size
        rng = np.random.default_rng(0)
        S = [sym.obs_matrix(g) for g in sym.elements]
        Ac = [sym.action_matrix(g) for g in sym.elements]
        self.B = 0.15 * sum(s @ rng.normal(size=(n, m)) @ a.T for s, a in zip(S, Ac)) / len(S) / math.sqrt(m)
        P = self.B @ np.linalg.pinv(self.B)
        self.A = 0.8 * np.eye(n) + 0.25 * P
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (m,), np.float32)
        self.total_steps = 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.s = self.np_random.normal(scale=0.3, size=self.A.shape[0])
        self.x = 0.0
        return self.s.astype(np.float32), {}

    def step(self, action):
        a = np.clip(action, -1, 1)
        self.s = self.A @ self.s + self.B @ a + 0.02 * self.np_random.normal(size=self.s.shape)
        self.x += 0.5 * self.dt
        self.total_steps += 1
        reward = 1.0 - 0.1 * float(a @ a) / len(a)
        if self.nan_at_step is not None and self.total_steps >= self.nan_at_step:
            reward = float("nan")
        info = {"com_state": np.array([self.x, 0, 0, 0.5, 0, 0]), "power": float(a @ a)}
        return self.s.astype(np.float32), reward, bool(np.linalg.norm(self.s) > 2.0), False, info

    def render(self):
        img = np.zeros((32, 32, 3), np.uint8)
        img[..., 0] = min(255, int(100 * np.linalg.norm(self.s)))
        return img


def toy_env(**kw):
    def make(config, render_mode=None):
        return gym.wrappers.TimeLimit(ToySymmetricEnv(config.robot, render_mode=render_mode, **kw),
                                      config.max_episode_steps)
    return make


def small_config(**kw):
    base = dict(hidden=(64, 64), batch_size=64, warmup_steps=200, buffer_size=10_000, max_episode_steps=200,
                checkpoint_interval=100, log_interval=50, seed=3)
    return SACConfig(**{**base, **kw})


# -- config and bad input ---------------------------------------------------------------------------------

def test_symmetry_modes_parse_and_bad_input_lists_valid_ones():
    assert parse_symmetry("none") == frozenset()
    assert parse_symmetry("loss+augment+equivariant") == {"loss", "augment", "equivariant"}
    for bad in ("mirror", "loss+", "", "none+loss"):
        with pytest.raises(ValueError, match="valid modes are 'none', 'loss', 'augment', 'equivariant'"):
            SACConfig(symmetry=bad)
    with pytest.raises(ValueError, match=r"unknown robot 'wheelbarrow': known robots are a1, bolt, go1, go2, solo, "
                                         r"solo12 \(or give the path of a robot card\)"):
        SACConfig(robot="wheelbarrow")
    with pytest.raises(ValueError, match="gamma"):
        SACConfig(gamma=1.5)
    assert SACConfig.from_dict(SACConfig(symmetry="loss").to_dict()) == SACConfig(symmetry="loss")


def test_cli_bad_robot_and_symmetry(capsys):
    assert cli(["train", "--robot", "wheelbarrow", "--steps", "10", "--out", "unused"]) == 2
    assert "known robots are a1, bolt, go1, go2, solo, solo12" in capsys.readouterr().err
    assert cli(["train", "--symmetry", "mirror", "--steps", "10", "--out", "unused"]) == 2
    assert "valid modes are 'none', 'loss', 'augment', 'equivariant'" in capsys.readouterr().err


# -- distribution and symmetry pieces ---------------------------------------------------------------------

def test_tanh_normal_log_prob_matches_change_of_variables():
    torch.manual_seed(0)
    agent = SACAgent(*make_networks(robot_symmetry(load_robot("bolt")), False, (32,))).double()
    mean, log_std, pi = agent.policy(3 * torch.randn(4000, 24, dtype=torch.float64))
    y, logp = pi.rsample_and_log_prob()
    # log p(y) = log N(x; μ, σ) − log|dy/dx| at x = atanh(y), the Jacobian by central differences
    ok = y.abs().max(-1).values < 0.999  # where the finite difference is well conditioned
    x, h = torch.atanh(y[ok]), 1e-5
    jac = (torch.tanh(x + h) - torch.tanh(x - h)) / (2 * h)
    ref = (torch.distributions.Normal(mean[ok], log_std[ok].exp()).log_prob(x) - jac.log()).sum(-1)
    assert ok.sum() > 2000
    assert torch.allclose(logp[ok], ref, rtol=1e-6, atol=1e-6)
    # saturated actions are scored on their own pre-tanh sample: finite; and the density integrates to one
    assert torch.isfinite(pi.rsample_and_log_prob()[1].float()).all()
    from torchrl.modules import TanhNormal
    grid = torch.linspace(-1 + 1e-7, 1 - 1e-7, 400_001, dtype=torch.float64)
    for loc, scale in ((0.0, 1.0), (1.5, 0.4), (-0.7, 2.0)):
        d = TanhNormal(torch.tensor([loc], dtype=torch.float64), torch.tensor([scale], dtype=torch.float64), event_dims=1)
        assert torch.trapezoid(d.log_prob(grid[:, None]).exp(), grid).item() == pytest.approx(1.0, abs=2e-3)


def test_symmetry_loss_and_error_zero_for_equivariant_actor_positive_for_mlp(sym):
    torch.manual_seed(0)
    obs = torch.randn(512, sym.obs_layout.size)
    loss = SymmetryLoss(sym, weight=1.0)
    for actor, equivariant in ((EquivariantActor(sym.obs_rep, sym.action_rep, sym.std_rep, (64, 64)), True),
                               (MLPActor(sym.obs_layout.size, sym.action_layout.size, (64, 64)), False)):
        mean, log_std = actor(obs)
        value, err = loss(actor, obs, mean, log_std).item(), symmetry_error(actor, sym, obs)
        if equivariant:
            assert value < 1e-5 and err < 1e-5
        else:
            assert value > 0.05 * (len(sym.elements) - 1) and err > 0.05
    # the loss is Σ_g E‖·‖ with weight, by hand for one element
    actor = MLPActor(sym.obs_layout.size, sym.action_layout.size, (16,))
    mean, log_std = actor(obs)
    manual = 0.0
    for g in sym.elements[1:]:
        m, ls = actor(obs @ torch.as_tensor(np.linalg.inv(sym.obs_matrix(g)).T, dtype=torch.float32))
        A = torch.as_tensor(sym.action_matrix(g), dtype=torch.float32)
        manual += ((mean - m @ A.T).norm(dim=-1) + (log_std.exp() - ls.exp() @ A.abs().T).norm(dim=-1)).mean()
    assert SymmetryLoss(sym, weight=2.5)(actor, obs, mean, log_std).item() == pytest.approx(2.5 * manual.item(), rel=1e-5)


def test_augment_gives_group_order_times_the_batch_correctly_mirrored(sym):
    torch.manual_seed(0)
    n, m, B = sym.obs_layout.size, sym.action_layout.size, 32
    batch = TensorDict(obs=torch.randn(B, n), action=torch.rand(B, m) * 2 - 1, reward=torch.rand(B),
                       next_obs=torch.randn(B, n), done=(torch.rand(B) < 0.2).float(), batch_size=[B])
    out = Augment(sym)(batch)
    G = len(sym.elements)
    assert out.batch_size == torch.Size([G * B]) and out["obs"].shape == (G * B, n)
    for k, g in enumerate(sym.elements):
        rows = slice(k * B, (k + 1) * B)
        S = torch.as_tensor(sym.obs_matrix(g), dtype=torch.float32)
        A = torch.as_tensor(sym.action_matrix(g), dtype=torch.float32)
        assert torch.allclose(out["obs"][rows], batch["obs"] @ S.T)
        assert torch.allclose(out["next_obs"][rows], batch["next_obs"] @ S.T)
        assert torch.allclose(out["action"][rows], batch["action"] @ A.T)
        assert torch.equal(out["reward"][rows], batch["reward"]) and torch.equal(out["done"][rows], batch["done"])


# -- the update --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["none", "loss", "augment", "equivariant", "loss+augment+equivariant"])
def test_sac_update_every_mode(mode):
    sym = robot_symmetry(load_robot("bolt"))
    modes = parse_symmetry(mode)
    torch.manual_seed(0)
    agent = SACAgent(*make_networks(sym, "equivariant" in modes, (32, 32)))
    B = 64
    batch = TensorDict(obs=torch.randn(B, 24), action=torch.rand(B, 6) * 2 - 1, reward=torch.rand(B),
                       next_obs=torch.randn(B, 24), done=torch.zeros(B), batch_size=[B])
    before = {k: v.clone() for k, v in agent.state_dict().items()}
    for _ in range(5):
        stats = sac_update(agent, batch, 0.995, 0.005, -6.0, Augment(sym) if "augment" in modes else None,
                           SymmetryLoss(sym) if "loss" in modes else None)
    assert all(math.isfinite(v.item()) for v in stats.values())
    after = agent.state_dict()
    for key in before:  # every parameter moved: actor, both critics, targets, temperature
        assert not torch.equal(before[key], after[key]), key
    for t, q in zip(agent.targets.parameters(), agent.critics.parameters()):
        assert not t.requires_grad and not torch.equal(t, q)
    if "equivariant" in modes:  # targets stay invariant: no stale or broken weight after Polyak updates
        obs, act = torch.randn(16, 24), torch.rand(16, 6)
        g = sym.elements[1]
        for q in [agent.critics, agent.targets, *agent.critics.unstack(), *agent.targets.unstack()]:
            assert torch.allclose(q(sym.mirror_obs(obs, g), sym.mirror_action(act, g)), q(obs, act), atol=1e-5)
        assert symmetry_error(agent.actor, sym, obs) < 1e-5



@pytest.mark.parametrize("mode", ["none", "loss+augment", "equivariant"])
def test_crossq_update_fits_its_target_without_target_critics(mode):
    """CrossQ's update: no targets; the critics' batch statistics are those of (s, a) and (s', a')
    together; the actor moves only on its steps (policy delay), against the critics' running statistics,
    leaving them in training mode; Q approaches the fixed point of its own target on a fixed batch; an
    equivariant agent's critics stay invariant."""
    from symslip.nets import BatchRenorm
    from symslip.sac.update import crossq_update

    sym = robot_symmetry(load_robot("bolt"))
    modes = parse_symmetry(mode)
    torch.manual_seed(0)
    agent = SACAgent(*make_networks(sym, "equivariant" in modes, (32, 32), "batch_renorm"), lr=3e-3,
                     targets=False, adam_beta1=0.5)
    assert agent.targets is None and agent.critic_opt.param_groups[0]["betas"] == (0.5, 0.999)
    assert not any(k.startswith("targets") for k in agent.state_dict())
    B = 64
    batch = TensorDict(obs=torch.randn(B, 24), action=torch.rand(B, 6) * 2 - 1, reward=torch.rand(B),
                       next_obs=torch.randn(B, 24), done=torch.ones(B), batch_size=[B])  # y = r: a fixed target
    norms = [m for m in agent.critics.modules() if isinstance(m, BatchRenorm)]
    seen = []
    norms[0].register_forward_hook(lambda m, inputs, out: seen.append(inputs[0].shape[1]))
    aug, reg = Augment(sym) if "augment" in modes else None, SymmetryLoss(sym) if "loss" in modes else None
    actor = {k: v.clone() for k, v in agent.actor.state_dict().items()}
    first = crossq_update(agent, batch, 0.99, 0.005, -6.0, aug, reg, actor_step=False)
    assert set(first) == {"q_loss"} and all(torch.equal(v, agent.actor.state_dict()[k]) for k, v in actor.items())
    n_crit = B * (len(sym.elements) if aug else 1)
    assert seen == [2 * n_crit]  # one critic call on the joint batch
    stats = crossq_update(agent, batch, 0.99, 0.005, -6.0, aug, reg, actor_step=True)
    assert seen[1:] == [2 * n_crit, B]  # the actor step's call, on B, in evaluation mode: no statistics moved
    assert int(norms[0].batches) == 2 and agent.critics.training
    assert not all(torch.equal(v, agent.actor.state_dict()[k]) for k, v in actor.items())
    assert {"q_loss", "actor_loss", "alpha_loss", "entropy"} <= set(stats)
    for _ in range(150):
        stats = crossq_update(agent, batch, 0.99, 0.005, -6.0, aug, reg, actor_step=False)
    assert stats["q_loss"] < 0.1 * first["q_loss"]
    if "equivariant" in modes:
        obs, act = torch.randn(16, 24), torch.rand(16, 6)
        g = sym.elements[1]
        for training in (True, False):
            agent.critics.train(training)
            q = agent.critics(torch.cat([obs, sym.mirror_obs(obs, g)]), torch.cat([act, sym.mirror_action(act, g)]))
            assert torch.allclose(q[:, :16], q[:, 16:], atol=1e-5)


def test_sac_update_uses_the_batch_discount_of_n_step_transitions():
    """A ``discount`` field of γ everywhere gives SAC's one-step update exactly; another discount does not."""
    sym = robot_symmetry(load_robot("bolt"))
    B = 32
    base = dict(obs=torch.randn(B, 24), action=torch.rand(B, 6) * 2 - 1, reward=torch.rand(B),
                next_obs=torch.randn(B, 24), done=torch.zeros(B))
    results = []
    for discount in (None, 0.995, 0.5):
        torch.manual_seed(0)
        agent = SACAgent(*make_networks(sym, False, (16, 16)))
        fields = base if discount is None else {**base, "discount": torch.full((B,), discount)}
        torch.manual_seed(1)
        results.append(sac_update(agent, TensorDict(fields, batch_size=[B]), 0.995, 0.005, -6.0)["q_loss"])
    assert results[0] == results[1] and results[0] != results[2]

def _n_step_batch(B, n, m, seed):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(obs=torch.randn(B, n, generator=g), action=torch.rand(B, m, generator=g) * 2 - 1,
                      reward=torch.rand(B, generator=g), next_obs=torch.randn(B, n, generator=g),
                      done=(torch.rand(B, generator=g) < 0.1).float(), discount=torch.full((B,), 0.97),
                      batch_size=[B])


def test_tanh_normal_sample_is_torchrls_draw_and_density():
    """Given the noise torchrl's TanhNormal draws, tanh_normal_sample gives its action and log-density
    (saturated actions included: both score the pre-tanh sample)."""
    from torchrl.modules import TanhNormal
    g = torch.Generator().manual_seed(0)
    mean, log_std = 4 * torch.randn(5000, 6, generator=g, dtype=torch.float64), torch.randn(5000, 6, generator=g,
                                                                                            dtype=torch.float64)
    torch.manual_seed(1)
    a, logp = TanhNormal(mean, log_std.exp(), event_dims=1).rsample_and_log_prob()
    torch.manual_seed(1)
    b, logq = tanh_normal_sample(mean, log_std, torch.randn(5000, 6, dtype=torch.float64))
    assert (a.abs() > 1 - 1e-6).any()
    assert torch.allclose(a, b, atol=1e-12) and torch.allclose(logp, logq, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("mode", ["equivariant", "loss+augment"])
def test_simultaneous_update_on_two_threads_is_the_serial_one_bit_for_bit(mode):
    """The actor step on a second thread (against snapshots) changes nothing: losses and every parameter
    equal the one-thread simultaneous update's exactly, and they moved."""
    sym, modes = robot_symmetry(load_robot("bolt")), parse_symmetry(mode)
    torch.manual_seed(0)
    nets = make_networks(sym, "equivariant" in modes, (32, 32), "layer")
    agents = [SACAgent(*copy.deepcopy(nets)) for _ in range(2)]
    start = copy.deepcopy(agents[0].state_dict())
    extra = (Augment(sym) if "augment" in modes else None, SymmetryLoss(sym) if "loss" in modes else None)
    threads = TwoThreads(agents[1])
    try:
        for step in range(4):
            batch = _n_step_batch(64, 24, 6, seed=step)
            stats = []
            for agent, two in zip(agents, (None, threads)):
                torch.manual_seed(step)
                stats.append(simultaneous_sac_update(agent, batch, 0.995, 0.005, -6.0, *extra, threads=two))
            assert all(torch.equal(stats[0][k], stats[1][k]) for k in stats[0])
    finally:
        threads.close()
    a, b = agents[0].state_dict(), agents[1].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert all(not torch.equal(a[k], start[k]) for k in a)


@pytest.mark.parametrize("frozen", [("critic_opt",), ("actor_opt", "alpha_opt")])
def test_simultaneous_update_halves_are_sac_updates(frozen):
    """The simultaneous update differs from sac_update only in the critics its actor step sees. With the
    critic step switched off (lr 0), its actor and α follow sac_update's; with the actor and α steps
    switched off, its critics and targets do (same weights, batches and noise)."""
    sym = robot_symmetry(load_robot("bolt"))
    torch.manual_seed(0)
    nets = make_networks(sym, True, (32, 32), "layer")
    agents = [SACAgent(*copy.deepcopy(nets)) for _ in range(2)]
    start = copy.deepcopy(agents[0].state_dict())
    for agent in agents:
        for name in frozen:
            for group in getattr(agent, name).param_groups:
                group["lr"] = 0.0
    for step in range(3):
        batch = _n_step_batch(64, 24, 6, seed=step)
        for agent, update in zip(agents, (sac_update, simultaneous_sac_update)):
            torch.manual_seed(step)
            update(agent, batch, 0.995, 0.005, -6.0)
    a, b = agents[0].state_dict(), agents[1].state_dict()
    still = ("critics.", "targets.") if frozen == ("critic_opt",) else ("actor.", "log_alpha")
    moving = [k for k in a if not k.startswith(still)]
    assert moving and all(torch.equal(a[k], start[k]) and torch.equal(b[k], start[k]) for k in a if k.startswith(still))
    for k in moving:
        assert not torch.equal(a[k], start[k]), k
        assert torch.allclose(a[k], b[k], atol=1e-5, rtol=1e-4), k


@pytest.mark.parametrize("mode", ["none", "equivariant", "loss+augment+equivariant"])
@pytest.mark.parametrize("critic_norm", ["layer", "none"])
def test_ensemble_update_matches_the_two_call_update(mode, critic_norm):
    """Same weights, batches and noise: the batched update (one CriticEnsemble call for both critics,
    one for both targets, stacked Adam, foreach Polyak step) gives the two-call update's losses and
    parameters (actor, both critics, both targets, temperature) and Adam moments to float round-off."""
    from symslip.sac.reference import TwoCriticAgent, two_call_sac_update

    sym = robot_symmetry(load_robot("bolt"))
    modes = parse_symmetry(mode)
    torch.manual_seed(0)
    nets = make_networks(sym, "equivariant" in modes, (64, 64), critic_norm)
    old, new = TwoCriticAgent(*copy.deepcopy(nets)), SACAgent(*copy.deepcopy(nets))
    extra = (Augment(sym) if "augment" in modes else None, SymmetryLoss(sym) if "loss" in modes else None)
    for step in range(4):
        batch = _n_step_batch(128, 24, 6, seed=step)
        torch.manual_seed(100 + step)
        a = two_call_sac_update(old, batch, 0.995, 0.005, -6.0, *extra)
        torch.manual_seed(100 + step)
        b = sac_update(new, batch, 0.995, 0.005, -6.0, *extra)
        for key in a:
            assert abs(a[key].item() - b[key].item()) <= 1e-5 * max(1.0, abs(a[key].item())), (step, key)
    # the old agent's state, stacked the way SACAgent loads an old checkpoint, is the new agent's state
    converted = SACAgent(*copy.deepcopy(nets))
    converted.load_state_dict(old.state_dict())
    converted.load_optim_state_dict(old.optim_state_dict())
    new_state = new.state_dict()
    for key, value in converted.state_dict().items():
        assert (value - new_state[key]).abs().max() < 1e-5, key
    for name in ("actor_opt", "critic_opt", "alpha_opt"):
        s1, s2 = getattr(converted, name).state_dict()["state"], getattr(new, name).state_dict()["state"]
        assert s1.keys() == s2.keys()
        for j in s1:
            for key in s1[j]:
                assert (s1[j][key] - s2[j][key]).abs().max() < 1e-5, (name, j, key)
    if "equivariant" in modes:  # the stacked invariant critics and targets stay invariant
        obs, act = torch.randn(64, 24), torch.rand(64, 6) * 2 - 1
        for g in sym.elements[1:]:
            for q in (new.critics, new.targets):
                assert (q(sym.mirror_obs(obs, g), sym.mirror_action(act, g)) - q(obs, act)).abs().max() < 1e-5


def test_old_two_critic_checkpoint_continues_like_the_old_agent():
    """An agent saved with its critics apart (critics.0 / critics.1, one Adam entry per tensor of each)
    loads into SACAgent, and the next updates match the old agent's own; another architecture is
    refused with a message naming the critics."""
    from symslip.sac.reference import TwoCriticAgent, two_call_sac_update

    sym = robot_symmetry(load_robot("bolt"))
    torch.manual_seed(0)
    old = TwoCriticAgent(*make_networks(sym, True, (32, 32), "layer"))
    for step in range(3):
        two_call_sac_update(old, _n_step_batch(64, 24, 6, seed=step), 0.995, 0.005, -6.0)
    saved = {"agent": copy.deepcopy(old.state_dict()), "optim": copy.deepcopy(old.optim_state_dict())}
    assert any(k.startswith("critics.1.") for k in saved["agent"])
    resumed = SACAgent(*make_networks(sym, True, (32, 32), "layer"))
    resumed.load_state_dict(saved["agent"])
    resumed.load_optim_state_dict(saved["optim"])
    for step in range(3, 6):
        batch = _n_step_batch(64, 24, 6, seed=step)
        torch.manual_seed(step)
        a = two_call_sac_update(old, batch, 0.995, 0.005, -6.0)
        torch.manual_seed(step)
        b = sac_update(resumed, batch, 0.995, 0.005, -6.0)
        assert all(abs(a[k].item() - b[k].item()) <= 1e-5 * max(1.0, abs(a[k].item())) for k in a)
    for member, critic in zip(resumed.critics.unstack(), old.critics):
        for (name, p), q in zip(member.named_parameters(), critic.parameters()):
            assert (p - q).abs().max() < 1e-5, name
    other = SACAgent(*make_networks(sym, True, (16, 16), "layer"))
    with pytest.raises(RuntimeError, match="critics"):
        other.load_state_dict(saved["agent"])
    with pytest.raises((ValueError, RuntimeError)):
        other.load_optim_state_dict(saved["optim"])


# -- training, resume, failure modes (toy env) ------------------------------------------------------------

@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("toy") / "run"
    config = small_config(total_steps=3000)
    trainer = train(config, out, env_fn=toy_env(), progress=False)
    return out, config, trainer


def test_training_beats_random_policy_and_writes_run_folder(toy_run):
    out, config, trainer = toy_run
    assert trainer.step == 3000
    for name in ("config.json", "metrics.csv", "eval.csv", "policy.pt", "checkpoints/latest"):
        assert (out / name).exists(), name
    assert list((out / "tb").glob("events.out.tfevents.*"))
    assert len(list((out / "checkpoints").glob("step_*.pt"))) == 1
    resolved = json.loads((out / "config.json").read_text())
    assert resolved["target_entropy"] == -6.0 and resolved["gamma"] == 0.995
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert any(r["q_loss"] for r in rows) and any(r["return"] for r in rows)
    result = evaluate(out, episodes=10, env_fn=toy_env())
    assert result["episode_length"] > 3 * np.mean(random_policy_lengths(config, episodes=20, env_fn=toy_env()))


def test_evaluate_starts_are_fresh_by_default(toy_run):
    """The periodic evaluation decides when a run stops, so ``evaluate`` tests on other starts."""
    out, config, _ = toy_run
    seeds = []

    def recording(config, render_mode=None):
        env = toy_env()(config, render_mode)
        reset = env.reset
        env.reset = lambda seed=None, **kw: (seeds.append(seed), reset(seed=seed, **kw))[1]
        return env

    result = evaluate(out, episodes=4, env_fn=recording)
    assert result["seed"] == TEST_SEED and seeds == [episode_seed(TEST_SEED, k) for k in range(4)]
    periodic = {episode_seed(EVAL_SEED, k) for k in range(1000)}
    training = {episode_seed(config.seed, k) for k in range(100_000)}
    assert not (set(seeds) & periodic) and not (set(seeds) & training)
    seeds.clear()
    evaluate(out, episodes=2, env_fn=recording, seed=EVAL_SEED)  # the periodic evaluation's own starts
    assert seeds == [episode_seed(EVAL_SEED, k) for k in range(2)]


def test_evaluate_reports_metrics_symmetry_error_and_video(toy_run, tmp_path):
    out, config, _ = toy_run
    result = evaluate(out, episodes=2, video=tmp_path / "gait.mp4", env_fn=toy_env())
    for key in ("episode_length", "return", "forward_speed", "cost_of_transport", "symmetry_error"):
        assert key in result
    assert result["forward_speed"] == pytest.approx(0.5)
    assert result["cost_of_transport"] > 0 and result["symmetry_error"] > 1e-3  # a plain MLP is not symmetric
    assert result["video"].endswith((".mp4", ".gif")) and (tmp_path / result["video"]).stat().st_size > 0
    longest = evaluate(out, episodes=3, video=tmp_path / "longest.gif", env_fn=toy_env(), video_episode="longest")
    assert longest["video_episode"] == int(np.argmax(longest["episode_lengths"]))
    with pytest.raises(ValueError, match="video_episode 5 is not one of the 3 episodes"):
        evaluate(out, episodes=3, video=tmp_path / "bad.gif", env_fn=toy_env(), video_episode=5)
    eq = tmp_path / "eq"
    train(small_config(total_steps=250, symmetry="equivariant"), eq, env_fn=toy_env(), progress=False)
    assert evaluate(eq, episodes=1, env_fn=toy_env())["symmetry_error"] < 1e-5


def check_resume_after_kill_is_bit_identical(tmp_path, config, env_fn, kill_at):
    straight = train(config(), tmp_path / "straight", env_fn=env_fn, progress=False)

    def kill(step):
        if step == kill_at:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        train(config(), tmp_path / "killed", env_fn=env_fn, progress=False, callback=kill)
    cut = load_checkpoint(latest_checkpoint(tmp_path / "killed"))["step"]
    assert kill_at - 200 <= cut < kill_at
    resumed = train(config(), tmp_path / "killed", resume=True, env_fn=env_fn, progress=False)
    # provenance.json: the start, and the resume at the checkpoint's step
    assert [[e["step"] for e in provenance.read(tmp_path / run)] for run in ("straight", "killed")] == [[0], [0, cut]]
    a, b = straight.agent.state_dict(), resumed.agent.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (tmp_path / "straight" / "metrics.csv").read_text() == (tmp_path / "killed" / "metrics.csv").read_text()
    evals = [[{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(open(run / "eval.csv"))]
             for run in (tmp_path / "straight", tmp_path / "killed")]
    with open(tmp_path / "straight" / "metrics.csv") as f:
        numbers = [int(r["episode"]) for r in csv.DictReader(f) if r["episode"]]
    assert len(numbers) == len(set(numbers))  # every episode (hence every reset seed) is new, across checkpoints
    interval = config().eval_interval
    assert evals[0] == evals[1] and len(evals[0]) == (config().total_steps // interval if interval else 0)
    if interval:  # the best periodic evaluation's policy: the same one, straight or killed and resumed
        best = [load_checkpoint(run / "best_policy.pt") for run in (tmp_path / "straight", tmp_path / "killed")]
        top = max(evals[0], key=lambda row: float(row["length"]))  # the first of the longest
        assert best[0]["eval"]["length"] == float(top["length"]) and best[0]["step"] == int(top["step"])
        assert best[0]["step"] == best[1]["step"]
        assert all(torch.equal(best[0]["actor"][k], best[1]["actor"][k]) for k in best[0]["actor"])


def test_provenance_names_the_machine_and_software_and_appends_each_start(tmp_path, monkeypatch):
    monkeypatch.setenv("MKL_CBWR", "COMPATIBLE")
    entry = provenance.provenance(step=120, threads=2)
    assert entry["step"] == 120 and entry["threads"] == 2 and entry["device"] == "cpu"
    assert entry["cpu_capability"] == torch.backends.cpu.get_cpu_capability() and entry["cpu"]
    assert entry["packages"]["torch"] == torch.__version__ and entry["packages"]["numpy"] == np.__version__
    assert entry["env"]["MKL_CBWR"] == "COMPATIBLE" and set(entry["env"]) <= set(provenance.NUMERIC_ENV)
    git = entry["symslip"]["git"]  # this checkout's commit (tests run from one)
    assert git is None or (len(git["commit"]) == 40 and isinstance(git["dirty"], bool))
    assert provenance.git_commit(tmp_path) is None  # not a checkout
    assert provenance.git_commit(Path(provenance.__file__).parent) is None  # inside one, not its top folder
    assert provenance.read(tmp_path) == []
    provenance.record(tmp_path, entry)
    assert provenance.record(tmp_path, {**entry, "step": 300}) == provenance.read(tmp_path)
    assert [e["step"] for e in provenance.read(tmp_path)] == [120, 300]


def test_resume_after_kill_is_bit_identical(tmp_path):
    config = lambda: small_config(total_steps=600, symmetry="loss+augment", utd_ratio=1.5,  # noqa: E731
                                  eval_interval=150)
    check_resume_after_kill_is_bit_identical(tmp_path, config, toy_env(), kill_at=470)


@pytest.mark.parametrize("update", ["sequential", "simultaneous", "crossq"])
def test_resume_with_several_envs_and_pink_noise_is_bit_identical(tmp_path, update):
    crossq = {"critic_norm": "batch_renorm", "policy_delay": 3, "adam_beta1": 0.5} if update == "crossq" else {}
    config = lambda: small_config(**{"total_steps": 600, "symmetry": "equivariant", "n_envs": 3,  # noqa: E731
                                     "utd_ratio": 0.5, "exploration": "pink", "eval_interval": 150, "n_step": 3,
                                     "critic_norm": "layer", "update": update, "threads": 2, **crossq})
    check_resume_after_kill_is_bit_identical(tmp_path, config, toy_env(), kill_at=471)


@pytest.mark.parametrize("update", ["sequential", "simultaneous", "crossq"])
def test_learner_threads_change_the_speed_not_the_numbers(tmp_path, monkeypatch, update):
    """A run on 2 torch threads ends with the 1-thread run's weights and metrics, bit for bit (GEMMs
    split their output, not their sums, across threads; the simultaneous update's actor step runs on a
    second thread); the run restores the caller's thread count.
    threads=0 takes OMP_NUM_THREADS where set, else the process's cores less its env workers."""
    from symslip.sac.trainer import learner_threads

    import symslip.sac.trainer as trainer_module
    snapshots = []

    class CountingThreads(TwoThreads):
        def snapshot(self) -> None:
            snapshots.append(torch.get_num_threads())
            super().snapshot()
    monkeypatch.setattr(trainer_module, "TwoThreads", CountingThreads)
    runs = {}
    for threads in (1, 2):
        crossq = {"critic_norm": "batch_renorm", "policy_delay": 3} if update == "crossq" else {"critic_norm": "layer"}
        config = small_config(total_steps=500, warmup_steps=100, hidden=(256, 256), batch_size=256,
                              symmetry="equivariant", n_step=3, threads=threads, update=update, **crossq)
        before = torch.get_num_threads()
        runs[threads] = train(config, tmp_path / f"t{threads}", env_fn=toy_env(), progress=False)
        assert torch.get_num_threads() == before
    a, b = runs[1].agent.state_dict(), runs[2].agent.state_dict()
    assert runs[1].updates > 200 and all(torch.equal(a[k], b[k]) for k in a)
    # the 2-thread simultaneous run stepped its actor on the second thread, kernels on one thread each
    assert snapshots == ([1] * runs[2].updates if update == "simultaneous" else [])
    assert (tmp_path / "t1" / "metrics.csv").read_text() == (tmp_path / "t2" / "metrics.csv").read_text()
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert learner_threads(small_config(threads=0)) == 3 and learner_threads(small_config(threads=2)) == 2
    monkeypatch.delenv("OMP_NUM_THREADS")
    cores = len(os.sched_getaffinity(0))
    assert learner_threads(small_config(threads=0)) == cores
    assert learner_threads(small_config(threads=0, n_envs=4, env_workers=1)) == max(1, cores - 1)
    with pytest.raises(ValueError, match="SACConfig.threads"):
        small_config(threads=-1)


def test_n_step_returns_match_a_direct_sum_and_lose_no_transition():
    """Every one-step transition comes out exactly once, with R = Σ_{j<k} γ^j r_{t+j}, s' = s_{t+k},
    discount γ^k, k = n unless the episode ended (terminated: done=1; truncated or cut: done=0)."""
    from symslip.sac.nstep import NStepReturns

    rng = np.random.default_rng(0)
    n, gamma, n_envs, steps = 3, 0.9, 2, 60
    windows = NStepReturns(n_envs, n, gamma)
    # per env: a stream of (obs id, reward, terminated, ended); obs k+1 is the successor of obs k
    streams = [[], []]
    out = []
    obs_id = np.zeros(n_envs)
    for t in range(steps):
        r = rng.uniform(size=n_envs)
        ended = rng.uniform(size=n_envs) < 0.15
        term = ended & (rng.uniform(size=n_envs) < 0.5)
        obs = np.stack([obs_id, obs_id], 1)
        nxt = obs + 1
        for i in range(n_envs):
            streams[i].append((obs_id[i], r[i], term[i], ended[i]))
        rows = windows.push(obs, obs[:, :1], r, nxt, term, ended)
        if rows is not None:
            out += [(o[0], a, ret, no[0], d, disc) for o, a, ret, no, d, disc in
                    zip(rows["obs"], rows["action"], rows["reward"], rows["next_obs"], rows["done"], rows["discount"])]
        obs_id = np.where(ended, obs_id + 1000, obs_id + 1)  # a reset jumps to new ids
    rows = windows.flush(np.stack([obs_id, obs_id], 1))
    out += [(o[0], a, ret, no[0], d, disc) for o, a, ret, no, d, disc in
            zip(rows["obs"], rows["action"], rows["reward"], rows["next_obs"], rows["done"], rows["discount"])]
    expected = []
    for stream in streams:
        for t, (o, _, _, _) in enumerate(stream):
            ret, k, done = 0.0, 0, 0.0
            while k < n and t + k < len(stream):
                _, r_k, term_k, ended_k = stream[t + k]
                ret += gamma ** k * r_k
                k += 1
                if ended_k:
                    done = float(term_k)
                    break
            expected.append((o, ret, o + k, done, gamma ** k))
    got = sorted((o, ret, no, d, disc) for o, _, ret, no, d, disc in out)
    assert len(got) == len(expected) == n_envs * steps
    np.testing.assert_allclose(np.array(got), np.array(sorted(expected)), rtol=1e-5)

    one = NStepReturns(1, 1, gamma)  # n = 1: SAC's own transitions, discount γ
    rows = one.push(np.ones((1, 2)), np.ones((1, 1)), np.array([0.5]), np.zeros((1, 2)), np.array([True]),
                    np.array([True]))
    assert rows["reward"][0] == 0.5 and rows["done"][0] == 1.0 and rows["discount"][0] == np.float32(gamma)
    with pytest.raises(ValueError, match="n >= 1"):
        NStepReturns(1, 0, gamma)


def test_policy_from_checkpoint_of_a_killed_run(tmp_path):
    """A run killed before it finished yields a small policy.pt from its latest checkpoint: the same
    actor, evaluable like a finished run's."""
    from symslip.sac import policy_from_checkpoint

    config = small_config(total_steps=600, symmetry="equivariant", checkpoint_interval=200)

    def kill(step):
        if step == 450:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "run", env_fn=toy_env(), progress=False, callback=kill)
    assert not (tmp_path / "run" / "policy.pt").exists()
    path = policy_from_checkpoint(tmp_path / "run", env_fn=toy_env())
    policy, ckpt = load_checkpoint(path), load_checkpoint(latest_checkpoint(tmp_path / "run"))
    assert policy["step"] == ckpt["step"] == 400 and "buffer" not in policy
    assert all(torch.equal(v, ckpt["agent"]["actor." + k]) for k, v in policy["actor"].items())
    assert evaluate(tmp_path / "run", episodes=1, env_fn=toy_env())["symmetry_error"] < 1e-5
    with pytest.raises(CheckpointError, match="no checkpoint"):
        policy_from_checkpoint(tmp_path / "empty", env_fn=toy_env())

def test_collector_gives_the_transitions_of_single_envs():
    """N envs in one collector step exactly as N separately driven envs with the same episode seeds."""
    from symslip.sac import Collector, episode_seed

    config = small_config()
    n, steps = 3, 120
    collector = Collector([toy_env()(config) for _ in range(n)], seed=7)
    assert collector.cut() == []  # nothing running yet
    collector.restart(0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, 6)).astype(np.float32)
    got = [collector.step(a) for a in actions]
    # Replay: episodes are numbered in start order, so each env's k-th episode has a known number.
    singles = [toy_env()(config) for _ in range(n)]
    starts = list(range(n))
    next_episode = n
    obs = [singles[i].reset(seed=episode_seed(7, i))[0] for i in range(n)]
    for t, batch in enumerate(got):
        finished = []
        for i in range(n):
            assert np.array_equal(batch.obs[i], obs[i])
            o, r, term, trunc, _ = singles[i].step(actions[t, i])
            assert np.array_equal(batch.next_obs[i], o) and batch.reward[i] == np.float32(r)
            assert batch.terminated[i] == term and batch.ended[i] == (term or trunc)
            obs[i] = o
            if term or trunc:
                finished.append(starts[i])
                starts[i] = next_episode
                obs[i] = singles[i].reset(seed=episode_seed(7, next_episode))[0]
                next_episode += 1
        assert [e.index for e in batch.finished] == finished
    assert next_episode > 2 * n  # episodes really ended and restarted
    with pytest.raises(ValueError, match="unknown exploration 'brown'; valid: 'white', 'pink'"):
        Collector(singles, seed=0, exploration="brown")


def test_pink_noise_is_temporally_correlated():
    from symslip.sac import Collector

    collector = Collector([toy_env()(small_config())], seed=1, exploration="pink", noise_horizon=1000)
    collector.restart(0)
    eps = np.stack([collector.epsilon_noise().numpy()[0] for _ in range(1000)])
    lag1 = np.mean([np.corrcoef(eps[:-1, j], eps[1:, j])[0, 1] for j in range(eps.shape[1])])
    assert lag1 > 0.5 and abs(eps.std() - 1.0) < 0.3
    white = Collector([toy_env()(small_config())], seed=1)
    w = np.stack([white.epsilon_noise().numpy()[0] for _ in range(1000)])
    assert abs(np.mean([np.corrcoef(w[:-1, j], w[1:, j])[0, 1] for j in range(w.shape[1])])) < 0.1


def test_presets_and_bad_values_are_named():
    from symslip.sac import PRESETS, preset_config
    from symslip.sac.presets import resolve_preset

    assert preset_config("paper") == SACConfig(preset="paper")  # the paper preset is SACConfig's defaults
    default = preset_config("default", seed=4)
    assert default.seed == 4 and default.action == "pd" and default.n_envs > 1 and default.symmetry == "equivariant"
    assert default.n_step == 3 and default.critic_norm == "layer"
    # Bolt runs: the feasible SLIP member, the gait clock, the stance bound, both leg rewards, the lateral term
    assert ((default.reference, default.clock, default.stance_bound, default.leg_reward, default.leg_clearance,
             default.swing_reward, default.leg_lateral) == ("feasible", "legs", True, 0.5, 0.03, 0.5, True))
    solo = preset_config("default", robot="solo")
    assert (solo.clock, solo.stance_bound) == ("legs", True) and solo.n_step == 3  # Solo trots
    assert (solo.reference, solo.leg_reward, solo.swing_reward, solo.leg_lateral) == ("paper", 0.5, 0.0, False)
    assert not preset_config("default", robot="solo", stance_bound=False).stance_bound  # fields win
    assert preset_config("paper", robot="solo").clock == "none"
    for robot in ("bolt", "solo"):  # no SLIP stance to keep
        const = preset_config("default", robot=robot, bound="const")
        assert (const.clock, const.stance_bound, const.reference) == ("none", False, "paper")
    assert (default.update, default.lr, solo.update, solo.lr) == ("simultaneous", 1e-3, "simultaneous", 1e-3)
    assert set(PRESETS) == {"paper", "default", "default-batch256", "default-no-gait-levers", "robust"}
    # robust: the default's gait levers, for a trot the flight bound's soft form over them, the randomisation
    robust_solo, robust_bolt = preset_config("robust", robot="solo"), preset_config("robust", robot="bolt")
    assert dataclasses.replace(robust_bolt.nominal(), preset="default") == preset_config("default", robot="bolt")
    assert dataclasses.replace(robust_solo.nominal(), preset="default", flight_reward=0.0) == solo
    assert robust_solo.flight_reward == 0.5 and robust_solo.randomise_push == 0.3
    assert preset_config("robust", robot="solo", bound="const").flight_reward == 0.0  # no SLIP stance, no levers
    assert resolve_preset("robust", robot="solo")[1]["flight_reward"] == "randomised gait levers (trot)"
    # batches of 128 for Bolt with SLIP only (measured there); default-batch256: the default with Bolt's 256
    assert (default.batch_size, solo.batch_size, preset_config("default", robot="bolt", bound="const").batch_size) == \
        (128, 256, 256)
    for robot in ("bolt", "solo"):
        b256 = preset_config("default-batch256", robot=robot)
        assert b256 == dataclasses.replace(preset_config("default", robot=robot), preset="default-batch256",
                                           batch_size=256)
    no_levers = preset_config("default-no-gait-levers", robot="bolt")  # the default without the run levers
    assert (no_levers.reference, no_levers.clock, no_levers.stance_bound, no_levers.leg_reward) == \
        ("paper", "none", False, 0.0)
    assert dataclasses.replace(no_levers, preset="default") == dataclasses.replace(
        default, seed=0, reference="paper", clock="none", stance_bound=False, leg_reward=0.0, leg_clearance=0.0,
        swing_reward=0.0, leg_lateral=False)
    assert preset_config("default-no-gait-levers", robot="solo") == dataclasses.replace(
        solo, preset="default-no-gait-levers", clock="none", stance_bound=False, leg_reward=0.0)
    with pytest.raises(ValueError, match="unknown preset 'fast'; valid presets: 'paper', 'default', "
                                         "'default-batch256', 'default-no-gait-levers', 'robust'"):
        preset_config("fast")
    with pytest.raises(ValueError, match="exploration"):
        SACConfig(exploration="ou")
    with pytest.raises(ValueError, match="n_envs"):
        SACConfig(n_envs=0)
    with pytest.raises(ValueError, match="n_step"):
        SACConfig(n_step=0)
    with pytest.raises(ValueError, match="critic_norm = 'batch'; valid: 'none', 'layer', 'batch_renorm'"):
        SACConfig(critic_norm="batch")
    with pytest.raises(ValueError, match="update = 'async'; valid: 'sequential', 'simultaneous', 'crossq'"):
        SACConfig(update="async")
    with pytest.raises(ValueError, match="critic_norm = 'batch_renorm' needs update = 'crossq' \\(got 'simultaneous'\\)"):
        SACConfig(critic_norm="batch_renorm", update="simultaneous")
    with pytest.raises(ValueError, match="policy_delay = 3 needs update = 'crossq'"):
        SACConfig(policy_delay=3)
    for bad in ({"policy_delay": 0, "update": "crossq"}, {"adam_beta1": 1.0}):
        with pytest.raises(ValueError, match=f"SACConfig.{next(iter(bad))}"):
            SACConfig(**bad)


def test_presets_follow_the_cards_gait_kind_not_its_name(tmp_path):
    """A card given by path resolves as the named card; a card under another name gets the levers of
    its gait kind (run: one leg per stance; trot: the diagonal pairs) and no per-robot override."""
    from symslip.robots.robot import CARDS_DIR
    from symslip.sac.presets import GAIT_LEVERS, preset_config, resolve_preset

    for robot in ("bolt", "solo"):
        for preset in ("default", "default-batch256", "default-no-gait-levers", "paper"):
            for bound in ("slip", "const"):
                named = preset_config(preset, robot=robot, bound=bound)
                by_path = preset_config(preset, robot=str(CARDS_DIR / f"{robot}.yaml"), bound=bound)
                assert dataclasses.replace(by_path, robot=robot) == named, (robot, preset, bound)
    for robot, kind in (("bolt", "run"), ("solo", "trot")):
        card = (CARDS_DIR / f"{robot}.yaml").read_text().replace(f"name: {robot}\n", f"name: my_{robot}\n")
        (tmp_path / f"my_{robot}.yaml").write_text(card)
        mine = preset_config("default", robot=str(tmp_path / f"my_{robot}.yaml"))
        levers = {k: getattr(mine, k) for k in GAIT_LEVERS[kind]}
        assert levers == GAIT_LEVERS[kind] and mine.batch_size == 256  # Bolt's batch 128 is Bolt's own
        assert dataclasses.replace(mine, robot=robot) == preset_config("default-batch256", robot=robot,
                                                                        preset="default")
    config, source = resolve_preset("default", robot="bolt", seed=3)
    assert config == preset_config("default", robot="bolt", seed=3) and set(source) == set(config.to_dict())
    assert (source["gamma"], source["lr"], source["clock"], source["batch_size"], source["seed"]) == \
        ("paper", "preset default", "gait levers (run)", "robot bolt", "given")
    assert resolve_preset("default", robot="solo", bound="const")[1]["clock"] == "paper"  # no levers without SLIP
    assert set(resolve_preset("paper", robot="solo")[1].values()) == {"paper", "preset paper", "given"}


def test_cli_prints_the_resolved_config_with_its_layers_and_reads_a_config_file(tmp_path, capsys):
    from symslip.robots.robot import CARDS_DIR
    from symslip.sac.presets import preset_config

    def printed(*argv):
        assert cli(["train", *argv, "--print-config"]) == 0
        rows = [line.split(None, 2) for line in capsys.readouterr().out.splitlines()[1:]]
        return {key: (json.loads(value), by) for key, value, by in rows}

    bolt = printed("--robot", "bolt", "--seed", "2")
    config = preset_config("default", robot="bolt", seed=2).to_dict()
    assert {k: v for k, (v, _) in bolt.items()} == config and not (tmp_path / "run").exists()
    assert (bolt["batch_size"], bolt["leg_lateral"], bolt["seed"], bolt["gamma"]) == (
        (128, "robot bolt"), (True, "gait levers (run)"), (2, "given"), (config["gamma"], "paper"))
    by_path = printed("--robot", str(CARDS_DIR / "bolt.yaml"), "--seed", "2")
    assert {k: v for k, v in by_path.items() if k != "robot"} == {k: v for k, v in bolt.items() if k != "robot"}
    SACConfig.from_dict({**config, "preset": "default-batch256", "batch_size": 256}).save(tmp_path / "config.json")
    again = printed("--config", str(tmp_path / "config.json"), "--steps", "300")
    assert again["batch_size"] == (256, f"config {tmp_path / 'config.json'}") and again["total_steps"] == (300, "given")
    assert again["preset"][0] == "default-batch256"
    for argv, message in ((["--config", str(tmp_path / "none.json")], "--config"),
                          (["--config", str(tmp_path / "config.json"), "--preset", "paper"], "--preset or --config"),
                          (["--preset", "fast"], "unknown preset 'fast'")):
        assert cli(["train", *argv, "--print-config"]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1


def test_nan_loss_stops_with_last_good_checkpoint_named(tmp_path):
    out = tmp_path / "nan"
    with pytest.raises(TrainingDiverged, match="non-finite loss at step") as exc:
        train(small_config(total_steps=2000), out, env_fn=toy_env(nan_at_step=700), progress=False)
    path = latest_checkpoint(out)
    assert str(path) in str(exc.value)
    state = load_checkpoint(path)
    diverged_at = int(str(exc.value).split("non-finite loss at step ")[1].split()[0])
    assert 700 <= diverged_at and state["step"] <= diverged_at  # the named checkpoint precedes the divergence
    assert all(torch.isfinite(v).all() for v in state["agent"].values())
    assert not (out / "policy.pt").exists()


def test_checkpoint_of_another_robot_is_rejected(tmp_path):
    out = tmp_path / "bolt"
    train(small_config(total_steps=250), out, env_fn=toy_env(), progress=False)
    msg = r"is from robot 'bolt' \(obs 24, action 6\), but this run is robot 'solo' \(obs 28, action 8\)"
    with pytest.raises(CheckpointError, match=msg):
        Trainer(small_config(total_steps=500, robot="solo"), out, env_fn=toy_env(), resume=True)
    with pytest.raises(CheckpointError, match=msg):
        evaluate(out, episodes=1, env_fn=toy_env(), robot="solo")
    with pytest.raises(CheckpointError, match="equivariant"):
        Trainer(small_config(total_steps=500, symmetry="equivariant"), out, env_fn=toy_env(), resume=True)
    with pytest.raises(CheckpointError, match="critic_norm='none', but this run has critic_norm='batch_renorm'"):
        Trainer(small_config(total_steps=500, update="crossq", critic_norm="batch_renorm"), out, env_fn=toy_env(),
                resume=True)
    with pytest.raises(CheckpointError, match="targets=True, but this run has targets=False"):  # CrossQ has none
        Trainer(small_config(total_steps=500, update="crossq"), out, env_fn=toy_env(), resume=True)
    with pytest.raises(ValueError, match="already holds a run"):
        Trainer(small_config(), out, env_fn=toy_env())


# -- Bolt (the real env) ----------------------------------------------------------------------------------

def _bolt_env_available():
    try:
        from symslip.envs import make_env  # noqa: F401
    except ImportError:
        return False
    return True


needs_bolt = pytest.mark.skipif(not _bolt_env_available(), reason="symslip.envs.make_env is not importable yet")


def _short_bolt_training(tmp_path, preset: str):
    """Bolt trained 1 200 steps (300 of them random warm-up) with ``preset``, and the same seed's policy
    at the end of its warm-up (the 8-env collector's step that crosses 300 pays two updates), each
    evaluated deterministically on 10 fresh starts."""
    from symslip.sac import preset_config

    config = preset_config(preset, robot="bolt", total_steps=1200, warmup_steps=300,
                           buffer_size=10_000, seed=0, curriculum_steps=600)
    train(config, tmp_path / "bolt", progress=False)
    train(dataclasses.replace(config, total_steps=config.warmup_steps), tmp_path / "untrained", progress=False)
    return evaluate(tmp_path / "bolt", episodes=10), evaluate(tmp_path / "untrained", episodes=10)


@needs_bolt
def test_short_bolt_training_without_gait_levers_moves_episode_length_and_return(tmp_path):
    """The learner's quick check, on the preset that learns fastest at this budget (the default without
    Bolt's running levers, the paper's SLIP reference). Measured (seeds 0–5): 33.5–47.5 steps and
    returns 22–35 after training, 18.3–26.4 steps and 16–23 untrained (which holds the PD posture and
    falls in the first stance), so the 1.4× and 1.2× margins hold for every seed tried (the smallest,
    seed 2's: 1.45× and 1.23×), not only a known-good one. (Random actions last 31.9 steps here but
    return only 4.8: their torques cost r_P.)"""
    result, before = _short_bolt_training(tmp_path, "default-no-gait-levers")
    assert result["episode_length"] > 1.4 * before["episode_length"]
    assert result["return"] > 1.2 * before["return"]
    assert sum(result["end_reasons"].values()) == 10
    assert all(why == "time limit" or why.endswith((" in stance", " in flight")) for why in result["end_reasons"])
    assert result["symmetry_error"] < 1e-4


@needs_bolt
def test_short_bolt_training_with_the_default_preset_gets_past_the_first_flight(tmp_path):
    """The default (Bolt runs: feasible SLIP member, clock, stance bound, leg rewards with the lateral
    term; the simultaneous update, lr 1e-3) learns slowly at first: its evaluations sit at ~15 steps for
    the first ~10k env steps. 1 200 steps already carry every fresh start through the first flight into
    the stance. Measured with ``default-batch256`` (seeds 0–5): 15.0 steps in all 10 episodes, every one
    ended by ż in the first stance, returns 4.0–5.1; before learning (the warm-up's policy, after the
    two updates of its last collector step) 3.0–8.0 steps and returns 0.9–3.5, mostly ended in the
    flight (ẋ, the PD posture's feet catching the ground) or by the stance bound, except seed 1's
    (15.0 steps, return 5.2, in stance). Seed 0's margins: 1.95x the length, 1.27x the return (seeds
    2–5: 1.9–5x, 1.15–4.8x). With the sequential update and lr 3e-4 seed 0 gave 2.3x and 1.9x. The
    default (Bolt's batch 128) gives seed 0 15.0 steps in all 10 episodes (ż in the first stance) against
    7.6 before learning: 1.97x the length, 1.43x the return (the other seeds not re-measured)."""
    result, before = _short_bolt_training(tmp_path, "default")
    assert result["episode_length"] > 1.8 * before["episode_length"]
    assert result["return"] > 1.2 * before["return"]
    assert sum(result["end_reasons"].values()) == 10
    assert all(why.endswith(" in stance") for why in result["end_reasons"])  # none ends in the flight
    assert any(why.endswith(" in flight") for why in before["end_reasons"])
    assert result["symmetry_error"] < 1e-4


@needs_bolt
def test_cli_train_eval_resume(tmp_path, capsys):
    out = str(tmp_path / "cli")
    small = ["--set", "warmup_steps=100", "--set", "batch_size=32", "--set", "hidden=[32,32]",
             "--set", "buffer_size=1000", "--no-progress"]
    assert cli(["train", "--robot", "bolt", "--speed", "1.05", "--bound", "slip", "--symmetry", "loss+augment",
                "--steps", "304", "--seed", "1", "--out", out, *small]) == 0
    assert "trained 304 steps" in capsys.readouterr().out
    assert (tmp_path / "cli" / "curves.png").is_file()  # the CLI plots; the trainer does not
    assert cli(["eval", out, "--episodes", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"episode_length", "return", "forward_speed", "cost_of_transport", "symmetry_error"} <= set(result)
    # A finished run keeps a checkpoint where it stopped, so more steps continue from there.
    assert load_checkpoint(latest_checkpoint(tmp_path / "cli"))["step"] == 304
    assert cli(["train", "--resume", out, "--steps", "400", "--no-progress"]) == 0
    assert json.loads((tmp_path / "cli" / "config.json").read_text())["total_steps"] == 400
    assert load_checkpoint(latest_checkpoint(tmp_path / "cli"))["step"] == 400
    assert cli(["train", "--resume", out, "--robot", "solo", "--steps", "500"]) == 2
    assert "is from robot 'bolt'" in capsys.readouterr().err



def test_cli_train_stops_on_sigterm_like_ctrl_c_and_resumes(tmp_path):
    """A training job killed with SIGTERM keeps its checkpoint, says how to continue, and resumes."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "term"
    small = ["--set", "warmup_steps=100", "--set", "batch_size=32", "--set", "hidden=[32,32]",
             "--set", "buffer_size=1000", "--set", "checkpoint_interval=200", "--no-progress"]
    cmd = [sys.executable, "-m", "symslip.cli", "train", "--preset", "paper", "--steps", "100000", "--out", str(out), *small]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not [p for p in (out / "checkpoints").glob("step_*.pt") if int(p.stem[5:]) > 0]:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and f"symslip train --resume {out}" in err
    assert cli(["train", "--resume", str(out), "--steps", "600", "--no-progress"]) == 0
    assert json.loads((out / "config.json").read_text())["total_steps"] == 600 and (out / "policy.pt").is_file()

@needs_bolt
def test_bolt_resume_after_kill_is_bit_identical(tmp_path):
    config = lambda: small_config(robot="bolt", total_steps=700, symmetry="augment", max_episode_steps=1000,  # noqa: E731
                                  n_envs=2, utd_ratio=0.5, action="pd", observation="joint_velocity",
                                  start="flight", exploration="pink", epsilon_start=1.5, curriculum_steps=500,
                                  eval_interval=200)
    check_resume_after_kill_is_bit_identical(tmp_path, config, None, kill_at=520)


@needs_bolt
def test_bolt_resume_with_the_default_preset_is_bit_identical(tmp_path):
    """Every mode the default preset uses on Bolt (equivariant nets, LayerNorm critics, 3-step returns,
    pink noise, 8 envs, PD targets, the ε curriculum, the feasible reference's IK flight starts, the
    gait clock, the stance bound, both leg rewards), smaller nets and batch. (Measured at full size,
    ``experiments/resume_check.py``: 30k steps killed at 8k match the straight run exactly.)"""
    from symslip.sac import preset_config

    config = lambda: preset_config("default", robot="bolt", total_steps=700, warmup_steps=200,  # noqa: E731
                                   hidden=(64, 64), batch_size=64, buffer_size=10_000, checkpoint_interval=200,
                                   log_interval=50, eval_interval=200, curriculum_steps=500, seed=3)
    check_resume_after_kill_is_bit_identical(tmp_path, config, None, kill_at=520)


# -- env workers: envs in worker processes, stepped while the learner updates ------------------------------

def warmup_transitions(run_dir, config, env_fn):
    """Every collector step's Batch (random warm-up actions only: no update) and the metrics.csv text."""
    trainer = Trainer(config, run_dir, env_fn=env_fn)
    batches, store = [], trainer._store
    trainer._store = lambda batch: (batches.append(batch), store(batch))
    trainer.run(progress=False)
    assert trainer.updates == 0
    return batches, (run_dir / "metrics.csv").read_text()


def assert_same_transitions(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for field in ("obs", "action", "reward", "next_obs", "terminated", "ended"):
            assert np.array_equal(getattr(x, field), getattr(y, field)), field
        assert x.finished == y.finished


@pytest.mark.parametrize("robot", ["toy", pytest.param("bolt", marks=needs_bolt)])
def test_env_workers_give_the_transitions_of_the_in_process_collector(tmp_path, robot):
    """Warm-up (random actions from the learner's RNG, no update): 3 envs in 2 workers give exactly
    the in-process collector's transitions, episode ends, resets and checkpoint cuts; on Bolt with a
    bound curriculum, whose ε must reach the workers' envs."""
    import multiprocessing as mp

    fields, env_fn = dict(n_envs=3, total_steps=600, warmup_steps=1000), toy_env()
    if robot == "bolt":
        fields, env_fn = dict(robot="bolt", speed=1.05, n_envs=3, total_steps=450, warmup_steps=1000,
                              max_episode_steps=1000, action="pd", start="flight", epsilon_start=1.5,
                              curriculum_steps=300), None
    local, local_metrics = warmup_transitions(tmp_path / "local", small_config(env_workers=0, **fields), env_fn)
    workers, workers_metrics = warmup_transitions(tmp_path / "workers", small_config(env_workers=2, **fields), env_fn)
    assert_same_transitions(local, workers)
    assert local_metrics == workers_metrics  # episode rows, cut episodes at the checkpoints included
    assert sum(b.ended.sum() for b in local) >= 3 and mp.active_children() == []


def trained_weights(run_dir, config, env_fn=None):
    return train(config, run_dir, env_fn=env_fn or toy_env(), progress=False).agent.state_dict()


def test_env_workers_lag_the_policy_one_step_whatever_their_number(tmp_path):
    """1 and 2 workers train identically (the lag is one collector step, not timing), which is not the
    in-process loop's training."""
    config = lambda w: small_config(total_steps=450, n_envs=3, env_workers=w, utd_ratio=0.7,  # noqa: E731
                                    symmetry="loss", eval_interval=150)
    one, two = (trained_weights(tmp_path / f"w{w}", config(w)) for w in (1, 2))
    assert all(torch.equal(one[k], two[k]) for k in one)
    assert (tmp_path / "w1" / "metrics.csv").read_text() == (tmp_path / "w2" / "metrics.csv").read_text()
    evals = [[r[:1] + r[2:] for r in csv.reader(open(tmp_path / run / "eval.csv"))] for run in ("w1", "w2")]
    assert evals[0] == evals[1] and len(evals[0]) == 4  # the header and 3 evaluations, all but wall_s
    local = trained_weights(tmp_path / "w0", config(0))
    assert not all(torch.equal(one[k], local[k]) for k in one)


def test_resume_with_env_workers_pink_noise_and_n_step_is_bit_identical(tmp_path):
    import multiprocessing as mp

    config = lambda: small_config(total_steps=600, symmetry="equivariant", n_envs=3, env_workers=2,  # noqa: E731
                                  utd_ratio=0.5, exploration="pink", eval_interval=150, n_step=3)
    check_resume_after_kill_is_bit_identical(tmp_path, config, toy_env(), kill_at=471)
    assert mp.active_children() == []  # the killed run's workers were stopped too


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="pinning needs Linux and two cores")
def test_split_affinity_pins_the_threads_and_workers_not_the_numbers(tmp_path, monkeypatch):
    """affinity="split": the main thread runs on the first half of the cores, the actor-step thread and
    the env workers (at idle priority) on the second, during the run; afterwards the caller's thread has its cores back.
    The weights and metrics are those of the unpinned run, bit for bit. With it, threads=0 does not
    reserve a core per env worker (they share the actor-step thread's half)."""
    import multiprocessing as mp

    from symslip.sac import cores
    from symslip.sac.trainer import learner_threads

    import symslip.sac.trainer as trainer_module
    allowed = cores.allowed()
    first, second = cores.halves(allowed)
    seen = []

    class Watching(TwoThreads):
        def snapshot(self) -> None:
            worker = [(set(os.sched_getaffinity(p.pid)), os.sched_getscheduler(p.pid)) for p in mp.active_children()]
            seen.append((cores.allowed(), self.pool.submit(cores.allowed).result(), worker))
            super().snapshot()
    monkeypatch.setattr(trainer_module, "TwoThreads", Watching)
    fields = dict(total_steps=300, warmup_steps=100, n_envs=2, env_workers=1, threads=2, update="simultaneous",
                  symmetry="equivariant", critic_norm="layer")
    runs = {a: train(small_config(affinity=a, **fields), tmp_path / a, env_fn=toy_env(), progress=False)
            for a in ("none", "split")}
    assert cores.allowed() == allowed
    split_seen = seen[len(seen) // 2:]
    assert len(split_seen) == runs["split"].updates > 40
    assert all(main == first and actor == second and workers == [(second, os.SCHED_IDLE)]
               for main, actor, workers in split_seen)
    assert all(main == allowed and actor == allowed for main, actor, _ in seen[:len(seen) // 2])
    a, b = runs["none"].agent.state_dict(), runs["split"].agent.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (tmp_path / "none" / "metrics.csv").read_text() == (tmp_path / "split" / "metrics.csv").read_text()
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    n = len(allowed)
    assert learner_threads(small_config(threads=0, n_envs=4, env_workers=1, affinity="split")) == n
    assert cores.halves({4, 0, 2}) == ({0, 2}, {4})
    with pytest.raises(ValueError, match="at least two"):
        cores.halves({0})
    with pytest.raises(ValueError, match=r"SACConfig.affinity = 'pinned'; valid: 'none', 'split'"):
        small_config(affinity="pinned")


def test_env_workers_bad_values_are_named():
    from symslip.sac.workers import split_envs

    assert [list(r) for r in split_envs(5, 2)] == [[0, 1, 2], [3, 4]]  # even, in env order
    assert [len(r) for r in split_envs(8, 3)] == [3, 3, 2]
    for bad in (-1, 4, 1.5):
        with pytest.raises(ValueError, match=r"env_workers = .*valid: an integer from 0 .* SACConfig.n_envs = 3"):
            SACConfig(n_envs=3, env_workers=bad)
    assert SACConfig(n_envs=3, env_workers=3).env_workers == 3


class FailingEnv(gym.Wrapper):
    """Raises in the 5th step of the episode reset with seed ``doomed_seed``, or at reset with it."""

    def __init__(self, env, doomed_seed, at="step"):
        super().__init__(env)
        self.doomed_seed, self.at, self.doomed, self.t = doomed_seed, at, False, 0

    def reset(self, *, seed=None, options=None):
        self.doomed, self.t = seed == self.doomed_seed, 0
        if self.doomed and self.at == "reset":
            raise RuntimeError("boom at reset")
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self.t += 1
        if self.doomed and self.t == 5:
            raise RuntimeError("boom")
        return self.env.step(action)


def test_failing_env_in_a_worker_is_named_and_no_worker_is_left(tmp_path):
    import multiprocessing as mp
    import os
    import signal

    from symslip.sac import EnvWorkerError, EnvWorkers, episode_seed

    make = toy_env()
    config = small_config(n_envs=3, env_workers=2, total_steps=600, seed=3)
    # episode k < 3 is env k's first: env 2 is worker 1's (envs 0-1 | 2), env 1 worker 0's
    for at, episode, where in (("step", 2, "worker 1 failed in step of env 2"),
                               ("reset", 1, "worker 0 failed in reset of env 1")):
        fn = lambda c, render_mode=None: FailingEnv(make(c), episode_seed(3, episode), at)  # noqa: B023, E731
        with pytest.raises(EnvWorkerError, match=f"env {where}: RuntimeError: boom") as exc:
            train(config, tmp_path / at, env_fn=fn, progress=False)
        assert "worker traceback" in str(exc.value) and mp.active_children() == []

    def broken(c, render_mode=None):
        raise OSError("no such robot")
    with pytest.raises(EnvWorkerError, match="env worker 0 failed in construction of env 0: OSError: no such robot"):
        EnvWorkers(lambda: broken(config), 3, 2)
    assert mp.active_children() == []

    workers = EnvWorkers(lambda: make(config), 3, 2)  # a worker killed from outside: named, not a hang
    os.kill(workers.procs[1].pid, signal.SIGKILL)
    with pytest.raises(EnvWorkerError, match=r"env worker 1 \(envs 2-2\) died \(exit code -9\)"):
        workers.reset([0, 1, 2], [0, 1, 2])
    workers.close()
    assert mp.active_children() == []


def test_task_settings_reach_the_envs_in_and_out_of_workers():
    """set_task(stance_bound=...) (the stance bound's curriculum) switches the bound of every env,
    in the learner's process and in a worker: a zero-action hop ends by the stance rule only with it on."""
    from symslip.envs import make_env
    from symslip.sac import EnvWorkers
    from symslip.sac.workers import LocalEnvs

    def make():
        return make_env("bolt", action="pd", epsilon=10.0, stance_bound=True)

    def hop_length(envs, steps=300) -> int:
        envs.reset([0], [0])
        for t in range(steps):
            envs.step_async(np.zeros((1, 6), np.float32))
            if envs.step_wait()[2][0]:
                return t + 1
        return steps

    local, workers = LocalEnvs([make()]), EnvWorkers(make, 1, 1)
    try:
        for envs in (local, workers):
            on = hop_length(envs)
            envs.set_task(stance_bound=False)
            off = hop_length(envs)
            envs.set_task(stance_bound=True)
            assert on < off == 300 and hop_length(envs) == on
    finally:
        local.close(), workers.close()
    with pytest.raises(ValueError, match="stance_bound_from"):
        SACConfig(stance_bound_from=1000)  # a curriculum for a stance bound that is off
    with pytest.raises(ValueError, match="flight_bound_from"):
        SACConfig(flight_bound_from=1000)
    flight = make_env("bolt", action="pd", epsilon=10.0, flight_bound=True)
    for on in (True, False, True):  # the nominal posture lands early: the flight bound ends it there
        flight.set_flight_bound(on)
        flight.reset(seed=0)
        ends = [flight.step(np.zeros(6))[2] for _ in range(20)]
        assert any(ends) == on
    flight.close()


def test_replay_state_holds_only_its_filled_rows_and_restores_exactly():
    """A checkpoint's buffer grows with the transitions in it, not with the capacity (a saved slice
    would carry its whole storage), and the restored buffer samples what the original would."""
    import io

    from symslip.sac.buffer import Replay

    rng = np.random.default_rng(0)

    def filled(n: int) -> Replay:
        r = Replay(100_000, 32, seed=3)
        r.add_batch(rng.normal(size=(n, 30)), rng.normal(size=(n, 6)), rng.normal(size=n), rng.normal(size=(n, 30)),
                    rng.integers(0, 2, n))
        return r

    sizes = {}
    for n in (100, 1000):
        f = io.BytesIO()
        torch.save(filled(n).state_dict(), f)
        sizes[n] = f.tell()
    per_row = (30 + 6 + 1 + 30 + 1) * 4
    assert sizes[1000] - sizes[100] == pytest.approx(900 * per_row, rel=0.01)
    assert sizes[100] < 100 * per_row + 50_000  # not the 100 000-row capacity (27 MB)
    original = filled(500)
    copy = Replay(100_000, 32, seed=99)
    f = io.BytesIO()
    torch.save(original.state_dict(), f)
    f.seek(0)
    copy.load_state_dict(torch.load(f, weights_only=False))
    assert len(copy) == 500
    for _ in range(3):
        a, b = original.sample(), copy.sample()
        assert all(torch.equal(a[k], b[k]) for k in a.keys())


def test_adam_step_is_optimizer_step_bit_for_bit():
    """`adam_step` (the fused kernel called without Optimizer.step's Python) moves the parameters and
    the optimizer state exactly as ``opt.step()``: from the first step (which creates the state), over
    steps where a parameter has no gradient, and after a state dict is loaded; other optimizers fall back."""
    from symslip.sac.adam import adam_step, fast_path, zero_grad

    def make():
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 2))
        return net, torch.optim.Adam(net.parameters(), lr=1e-2, betas=(0.5, 0.999), fused=True)

    (net_a, opt_a), (net_b, opt_b) = make(), make()
    assert fast_path(opt_a) and not fast_path(torch.optim.SGD(net_a.parameters(), lr=0.1))
    x = torch.randn(16, 5, generator=torch.Generator().manual_seed(1))
    for k in range(6):
        for net, opt, step in ((net_a, opt_a, lambda o: o.step()), (net_b, opt_b, adam_step)):
            zero_grad(opt)
            assert all(p.grad is None for p in net.parameters())
            out = net(x)
            loss = out[:, 0].square().mean() if k == 3 else out.square().mean() + out.sum()  # k = 3: one bias no grad
            loss.backward(inputs=list(net.parameters())[:3] if k == 3 else None)
            step(opt)
        for pa, pb in zip(net_a.parameters(), net_b.parameters()):
            assert torch.equal(pa, pb)
        if k == 2:  # a reloaded state (new tensors) is read, not a stale copy
            opt_b.load_state_dict(copy.deepcopy(opt_a.state_dict()))
    sa, sb = opt_a.state_dict()["state"], opt_b.state_dict()["state"]
    assert sa.keys() == sb.keys() and all(torch.equal(sa[i][k], sb[i][k]) for i in sa for k in sa[i])
    assert float(sa[0]["step"]) == 6 and float(sa[3]["step"]) == 5
