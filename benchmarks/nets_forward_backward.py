"""Time a SAC-like update for plain MLPs, symslip.nets equivariant nets and naive escnn.nn nets.

One torch thread, batch 256, Solo-like K4 representations, 2x256 hidden layers. The variants
are measured in interleaved rounds (order rotated every round) in one run, as thread CPU time
so that other processes on a shared machine disturb the ratios less; medians and ratios are
printed.
Run from the repository root: python benchmarks/nets_forward_backward.py
"""
from __future__ import annotations

import argparse
import copy
import statistics
import time

import escnn.nn as enn
import torch
from escnn.gspaces import no_base_space
from torch import Tensor, nn

from symslip.nets import (LOG_STD_MAX, LOG_STD_MIN, EquivariantActor, EquivariantLinear,
                          InvariantCritic, MLPActor, MLPCritic, RegularLinear, regular_matrices)

from symslip import load_robot, robot_symmetry


class EscnnActor(nn.Module):
    """The naive reference: escnn.nn.Linear layers (basis expansion at every training forward)."""

    def __init__(self, obs_rep, act_rep, std_rep, width: int = 256) -> None:
        super().__init__()
        group = obs_rep.group
        space = no_base_space(group)
        self.t_in = enn.FieldType(space, [obs_rep])
        hid = enn.FieldType(space, [group.regular_representation] * (width // group.order()))
        out = enn.FieldType(space, [act_rep, std_rep])
        self.net = enn.SequentialModule(enn.Linear(self.t_in, hid), enn.ReLU(hid), enn.Linear(hid, hid),
                                        enn.ReLU(hid), enn.Linear(hid, out))
        self.act_dim = act_rep.size

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        mean, log_std = self.net(enn.GeometricTensor(obs, self.t_in)).tensor.split(self.act_dim, -1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)


class EscnnCritic(nn.Module):
    def __init__(self, obs_rep, act_rep, width: int = 256) -> None:
        super().__init__()
        group = obs_rep.group
        space = no_base_space(group)
        self.t_in = enn.FieldType(space, [obs_rep, act_rep])
        hid = enn.FieldType(space, [group.regular_representation] * (width // group.order()))
        out = enn.FieldType(space, [group.trivial_representation])
        self.net = enn.SequentialModule(enn.Linear(self.t_in, hid), enn.ReLU(hid), enn.Linear(hid, hid),
                                        enn.ReLU(hid), enn.Linear(hid, out))

    def forward(self, obs: Tensor, act: Tensor) -> Tensor:
        x = enn.GeometricTensor(torch.cat([obs, act], -1), self.t_in)
        return self.net(x).tensor.squeeze(-1)


def gathers_only(net: nn.Module, group) -> nn.Module:
    """Ablation: hidden→hidden layers as orbit-gather EquivariantLinear instead of RegularLinear."""
    for i, m in enumerate(net.net):
        if isinstance(m, RegularLinear):
            n = group.order()
            net.net[i] = EquivariantLinear(regular_matrices(group, m.in_features // n),
                                           regular_matrices(group, m.out_features // n))
    return net


class SAC:
    """Actor, two critics, two Polyak targets, learned temperature, one Adam over everything."""

    def __init__(self, actor: nn.Module, critics: list[nn.Module], act_dim: int) -> None:
        self.actor, self.critics = actor, critics
        self.targets = [copy.deepcopy(c).requires_grad_(False) for c in critics]
        self.log_alpha = nn.Parameter(torch.zeros(()))
        params = [*actor.parameters(), *(p for c in critics for p in c.parameters()), self.log_alpha]
        self.opt = torch.optim.Adam(params, lr=3e-4, fused=True)  # as symslip.sac does on CPU
        self.target_entropy = -float(act_dim)

    def _sample(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        mean, log_std = self.actor(obs)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mean) / std) ** 2 - log_std - 0.9189385).sum(-1) \
            - torch.log1p(-a.pow(2) + 1e-6).sum(-1)
        return a, logp

    def step(self, obs: Tensor, act: Tensor, rew: Tensor, next_obs: Tensor, done: Tensor) -> None:
        alpha = self.log_alpha.exp()
        with torch.no_grad():
            next_a, next_logp = self._sample(next_obs)
            next_q = torch.min(*(t(next_obs, next_a) for t in self.targets))
            y = rew + 0.995 * (1 - done) * (next_q - alpha * next_logp)
        new_a, logp = self._sample(obs)
        critic_loss = sum(((c(obs, act) - y) ** 2).mean() for c in self.critics)
        actor_loss = (alpha.detach() * logp - torch.min(*(c(obs, new_a) for c in self.critics))).mean()
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.opt.zero_grad()
        (critic_loss + actor_loss + alpha_loss).backward()
        self.opt.step()
        with torch.no_grad():
            for target, critic in zip(self.targets, self.critics):
                for tp, p in zip(target.parameters(), critic.parameters()):
                    tp.lerp_(p, 0.005)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--steps", type=int, default=20, help="SAC steps per variant per round")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    sym = robot_symmetry(load_robot("solo"))  # K4, the robot's real observation/action representations
    obs_rep, act_rep, std_rep = sym.obs_rep, sym.action_rep, sym.std_rep
    n_obs, n_act = obs_rep.size, act_rep.size
    variants = {
        "plain MLP": SAC(MLPActor(n_obs, n_act), [MLPCritic(n_obs, n_act) for _ in range(2)], n_act),
        "symslip equivariant": SAC(EquivariantActor(obs_rep, act_rep, std_rep),
                                   [InvariantCritic(obs_rep, act_rep) for _ in range(2)], n_act),
        "equivariant, gathers only": SAC(
            gathers_only(EquivariantActor(obs_rep, act_rep, std_rep), obs_rep.group),
            [gathers_only(InvariantCritic(obs_rep, act_rep), obs_rep.group) for _ in range(2)],
            n_act),
        "escnn.nn.Linear": SAC(EscnnActor(obs_rep, act_rep, std_rep),
                               [EscnnCritic(obs_rep, act_rep) for _ in range(2)], n_act),
    }
    b = args.batch
    batch = (torch.randn(b, n_obs), torch.rand(b, n_act) * 2 - 1, torch.randn(b),
             torch.randn(b, n_obs), (torch.rand(b) < 0.05).float())
    times: dict[str, list[float]] = {name: [] for name in variants}
    for sac in variants.values():  # warm-up
        for _ in range(5):
            sac.step(*batch)
    names = list(variants)
    for k in range(args.rounds):
        for name in names[k % len(names):] + names[:k % len(names)]:
            t0 = time.thread_time()
            for _ in range(args.steps):
                variants[name].step(*batch)
            times[name].append((time.thread_time() - t0) / args.steps)
    med = {name: statistics.median(t) for name, t in times.items()}
    print(f"SAC-like update, batch {b}, obs {n_obs}, act {n_act}, K4, hidden 2x256, 1 thread, "
          f"median of {args.rounds} rounds x {args.steps} steps (thread CPU time)")
    for name, t in med.items():
        n_params = sum(p.numel() for p in variants[name].opt.param_groups[0]["params"])
        print(f"  {name:26s} {t * 1e3:7.2f} ms/update   {n_params:7d} trainable parameters")
    plain = med["plain MLP"]
    print(f"ratio equivariant/plain = {med['symslip equivariant'] / plain:.3f}  (target <= 1.15)")
    print(f"ratio equivariant, gathers only/plain = "
          f"{med['equivariant, gathers only'] / plain:.3f}  (ablation: no RegularLinear)")
    print(f"ratio escnn/plain       = {med['escnn.nn.Linear'] / plain:.3f}")


if __name__ == "__main__":
    main()
