"""The SAC agent (actor, twin critics and their targets, temperature) and its update, in two orders:
`sac_update` (the actor step after the critic step, against the fresh critics) and
`simultaneous_sac_update` (every loss at the starting parameters; its two steps can run at once);
and `crossq_update`, CrossQ's form of it (no targets; batch-renormalised critics)."""
from __future__ import annotations

import copy
import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial

import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import Tensor, nn
from torchrl.modules import TanhNormal

from symslip.nets.ensemble import CriticEnsemble
from symslip.sac.adam import adam_step, zero_grad
from symslip.sac.cores import pin as cores_pin

ActorRegulariser = Callable[[nn.Module, Tensor, Tensor, Tensor], Tensor]
"""(actor, obs, mean, log_std) -> scalar added to the actor loss (e.g. :class:`SymmetryLoss`)."""


def assemble_agent(agent: nn.Module, actor: nn.Module, critics: nn.Module, lr: float, init_alpha: float,
                   device: torch.device | str, targets: bool = True, adam_beta1: float = 0.9) -> None:
    """Give ``agent`` its SAC parts: the actor, the twin ``critics`` (one module holding both), their
    Polyak targets (None without ``targets``), log α, and one Adam per loss (β = (adam_beta1, 0.999))."""
    agent.actor = actor.to(device)
    agent.critics = critics.to(device)
    agent.targets = copy.deepcopy(agent.critics).requires_grad_(False) if targets else None
    agent.log_alpha = nn.Parameter(torch.tensor(math.log(init_alpha), device=device))
    # fused Adam: ~2x cheaper steps than the default on CPU
    adam = {"lr": lr, "betas": (adam_beta1, 0.999), "fused": True}
    agent.actor_opt = torch.optim.Adam(agent.actor.parameters(), **adam)
    agent.critic_opt = torch.optim.Adam(agent.critics.parameters(), **adam)
    agent.alpha_opt = torch.optim.Adam([agent.log_alpha], **adam)


class SACAgent(nn.Module):
    """Actor, critics q1 q2, target critics (Polyak copies), log α, and one Adam per loss.

    The twin critics are one `CriticEnsemble` (``critics``, parameters stacked along a leading
    dimension of 2: one call evaluates both), and so are their targets (``targets``); the critic
    Adam steps the stacked tensors. State dicts of the older layout, with the two critics apart
    under ``critics.0`` / ``critics.1`` (and ``targets.0`` / ``targets.1``), load too, and so do
    their optimizer states (`load_optim_state_dict`). Without ``targets`` (CrossQ) ``targets`` is None.
    """

    def __init__(self, actor: nn.Module, critic1: nn.Module, critic2: nn.Module,
                 lr: float = 3e-4, init_alpha: float = 1.0, device: torch.device | str = "cpu",
                 targets: bool = True, adam_beta1: float = 0.9) -> None:
        super().__init__()
        assemble_agent(self, actor, CriticEnsemble([critic1, critic2]), lr, init_alpha, device, targets, adam_beta1)
        self._register_load_state_dict_pre_hook(self._stack_two_critic_state)

    def _stack_two_critic_state(self, state: dict, prefix: str, *_) -> None:
        """Load hook: rewrite an older state dict's ``critics.<i>.*`` / ``targets.<i>.*`` entries
        (two separate critic modules) into the ensembles' stacked entries, in place."""
        for which in ("critics", "targets"):
            head = f"{prefix}{which}."
            members: dict[int, dict] = {}
            for key in [k for k in state if k.startswith(head) and k[len(head):].split(".")[0].isdigit()]:
                index, _, rest = key[len(head):].partition(".")
                members.setdefault(int(index), {})[rest] = state.pop(key)
            ensemble: CriticEnsemble | None = getattr(self, which)
            if not members or ensemble is None:
                continue
            if sorted(members) != list(range(ensemble.k)):
                raise RuntimeError(f"state dict has {which} {sorted(members)}, this agent has {ensemble.k} "
                                   f"(stacked in one CriticEnsemble)")
            try:
                stacked = ensemble.stack_state_dicts([members[i] for i in range(ensemble.k)])
            except (KeyError, RuntimeError) as exc:
                raise RuntimeError(f"cannot load the separate {which} of an older state dict into this "
                                   f"agent's CriticEnsemble (another architecture?): {exc}") from exc
            state.update({head + k: v for k, v in stacked.items()})

    def policy(self, obs: Tensor) -> tuple[Tensor, Tensor, TanhNormal]:
        """(mean, log_std, π(·|obs)) with π = tanh(N(mean, exp(log_std)))."""
        mean, log_std = self.actor(obs)
        return mean, log_std, TanhNormal(mean, log_std.exp(), event_dims=1)

    @torch.no_grad()
    def act(self, obs: Tensor, deterministic: bool = False) -> Tensor:
        """An action of π(·|obs) (tanh of the mean when deterministic)."""
        mean, log_std = self.actor(obs)
        return torch.tanh(mean if deterministic else mean + log_std.exp() * torch.randn_like(mean))

    def optim_state_dict(self) -> dict:
        return {name: getattr(self, name).state_dict() for name in ("actor_opt", "critic_opt", "alpha_opt")}

    def load_optim_state_dict(self, state: dict) -> None:
        """Load `optim_state_dict`'s output; a critic optimizer state of the older layout (one
        entry per tensor of each separate critic) is stacked like the critics' parameters."""
        for name, s in state.items():
            if name == "critic_opt":
                s = self._stack_critic_optim_state(s)
            getattr(self, name).load_state_dict(s)

    def _stack_critic_optim_state(self, state: dict) -> dict:
        names = [name for name, _ in self.critics.named_parameters()]
        (group,) = state["param_groups"]
        if len(group["params"]) == len(names):
            return state
        member = self.critics.member_parameter_names()
        k = self.critics.k
        if len(group["params"]) != k * len(member):
            raise ValueError(f"critic optimizer state for {len(group['params'])} tensors; this agent's critics "
                             f"have {len(names)} stacked ({k} x {len(member)} separate)")
        old = [state["state"].get(i, {}) for i in group["params"]]  # critic 0's tensors, then critic 1's
        per_member = [dict(zip(member, old[i * len(member):(i + 1) * len(member)])) for i in range(k)]
        new: dict[int, dict] = {}
        keys = set().union(*(s.keys() for s in old))
        for key in keys:
            if key == "step":
                steps = {float(s[key]) for s in old if key in s}
                if len(steps) > 1:
                    raise ValueError(f"separate critics' optimizer steps differ: {sorted(steps)}")
                for j in range(len(names)):
                    new.setdefault(j, {})[key] = next(s[key] for s in old if key in s).clone()
                continue
            stacked = self.critics.stack_state_dicts(
                [{n: s[key] for n, s in m.items()} for m in per_member], names)
            for j, (n, param) in enumerate(self.critics.named_parameters()):
                if stacked[n].shape != param.shape:
                    raise ValueError(f"critic optimizer state {key} of {n} stacks to {tuple(stacked[n].shape)}, "
                                     f"the parameter is {tuple(param.shape)} (another architecture?)")
                new.setdefault(j, {})[key] = stacked[n]
        return {"state": new, "param_groups": [{**group, "params": list(range(len(names)))}]}


def critic_batch(batch: TensorDict, augment: Callable[[TensorDict], TensorDict] | None,
                 gamma: float) -> tuple[Tensor, ...]:
    """(s, a, r, s', d, discount) of the critic batch B_Q = augment(B) (B itself without augmentation);
    discount is the batch's ``discount`` field (γ^k of n-step transitions) where it has one, else γ."""
    crit = augment(batch) if augment is not None else batch
    discount = crit["discount"] if "discount" in crit.keys() else gamma
    return (*(crit[k] for k in ("obs", "action", "reward", "next_obs", "done")), discount)


def _step(opt: torch.optim.Optimizer, loss: Tensor, params: list[Tensor] | None = None) -> None:
    zero_grad(opt)
    loss.backward(inputs=params)
    adam_step(opt)  # opt.step(), bit for bit, without its Python


def sac_update(agent: SACAgent, batch: TensorDict, gamma: float, tau: float, target_entropy: float,
               augment: Callable[[TensorDict], TensorDict] | None = None,
               actor_reg: ActorRegulariser | None = None) -> dict[str, Tensor]:
    """One SAC gradient step on a batch of (s, a, r, s', d) (Haarnoja et al. 2018, automatic α).

    Critics, on the critic batch B_Q = augment(B) (B itself without augmentation)::

        y = r + γ (1 − d) [ min_i Q̄_i(s', a') − α log π(a'|s') ],   a' ~ π(·|s')

    (for n-step transitions, r is the discounted n-step return and the batch's ``discount`` = γ^k
    replaces γ.)
        L_Q = Σ_i E_{B_Q} (Q_i(s, a) − y)²

    Actor, on B, with the freshly updated critics::

        L_π = E_B [ α log π(ã|s) − min_i Q_i(s, ã) ] + L_reg,   ã = tanh(μ(s) + σ(s) ε) ~ π(·|s)

    with L_reg e.g. the symmetry loss L_sym. Temperature, towards entropy H̄ = target_entropy::

        L_α = −E_B [ log α · (log π(ã|s) + H̄) ]

    Targets: Q̄_i ← (1 − τ) Q̄_i + τ Q_i. π is the tanh-squashed Gaussian (torchrl ``TanhNormal``),
    its log-density scored on the very pre-tanh sample that made the action. Both critics (and both
    targets) are evaluated by one `CriticEnsemble` call, and the targets move by one foreach lerp;
    ``symslip.sac.reference.two_call_sac_update`` is the same update with one call per critic.
    Returns the detached losses, α and the policy entropy estimate −E log π.
    """
    obs, action, reward, next_obs, done, discount = critic_batch(batch, augment, gamma)
    alpha = agent.log_alpha.detach().exp()

    with torch.no_grad():
        next_action, next_logp = agent.policy(next_obs)[2].rsample_and_log_prob()
        q_next = agent.targets(next_obs, next_action).amin(0) - alpha * next_logp
        y = reward + discount * (1.0 - done) * q_next
    q_loss = (agent.critics(obs, action) - y).square().mean(-1).sum()  # Σ_i MSE(Q_i, y)
    _step(agent.critic_opt, q_loss)

    losses = actor_alpha_step(agent, batch["obs"], alpha, target_entropy, actor_reg,
                              lambda o, a: agent.critics(o, a).amin(0))
    with torch.no_grad():
        torch._foreach_lerp_(list(agent.targets.parameters()), list(agent.critics.parameters()), tau)
    return {"q_loss": q_loss.detach(), **losses}


def actor_alpha_step(agent: nn.Module, obs: Tensor, alpha: Tensor, target_entropy: float,
                     actor_reg: ActorRegulariser | None, q_min: Callable[[Tensor, Tensor], Tensor],
                     noise: Tensor | None = None) -> dict[str, Tensor]:
    """The actor and temperature steps of :func:`sac_update` (L_π + L_reg, then L_α), with
    ``q_min(s, a)`` = min_i Q_i(s, a) of the critics the actor is to follow, ã drawn by torchrl's
    TanhNormal or, given ``noise``, by :func:`tanh_normal_sample`; returns their detached losses."""
    if noise is None:
        mean, log_std, pi = agent.policy(obs)
        pi_action, logp = pi.rsample_and_log_prob()
    else:
        mean, log_std = agent.actor(obs)
        pi_action, logp = tanh_normal_sample(mean, log_std, noise)
    actor_loss = (alpha * logp - q_min(obs, pi_action)).mean()
    reg = actor_reg(agent.actor, obs, mean, log_std) if actor_reg is not None else torch.zeros(())
    _step(agent.actor_opt, actor_loss + reg, list(agent.actor.parameters()))

    alpha_loss = -(agent.log_alpha * (logp.detach() + target_entropy)).mean()
    _step(agent.alpha_opt, alpha_loss)
    return {"actor_loss": actor_loss.detach(), "sym_loss": reg.detach(), "alpha_loss": alpha_loss.detach(),
            "alpha": alpha, "entropy": -logp.detach().mean()}


class TwoThreads:
    """A second thread for :func:`simultaneous_sac_update`, and the snapshots that let its two steps
    run at once: the actor step reads ``critics`` (a copy of the agent's critics at the update's
    start) while the critic step, on the calling thread, moves the agent's own; the critic step's
    target reads ``actor`` (a copy of the agent's actor) while the actor step moves the agent's own.
    torch's kernels release the GIL, so on two cores the two steps overlap. ``cores``: the cores the
    second thread runs on (`symslip.sac.cores.pin`); None leaves it to the scheduler."""

    def __init__(self, agent: SACAgent, cores: set[int] | None = None) -> None:
        pin = None if cores is None else partial(cores_pin, set(cores))
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="symslip-actor-step", initializer=pin)
        self.actor = copy.deepcopy(agent.actor).requires_grad_(False)
        self.critics = copy.deepcopy(agent.critics).requires_grad_(False)
        self._pairs = [(list(self.actor.parameters()), list(agent.actor.parameters())),
                       (list(self.critics.parameters()), list(agent.critics.parameters()))]

    @torch.no_grad()
    def snapshot(self) -> None:
        for copies, params in self._pairs:
            torch._foreach_copy_(copies, params)

    def close(self) -> None:
        self.pool.shutdown(wait=True)


def tanh_normal_sample(mean: Tensor, log_std: Tensor, noise: Tensor) -> tuple[Tensor, Tensor]:
    """(a, log π(a|s)) for a = tanh(u), u = μ + σ·noise: the log-density of the Gaussian at u less
    Σ log(1 − tanh²u) = Σ 2(log 2 − u − softplus(−2u)), the stable form of the tanh Jacobian."""
    u = mean + log_std.exp() * noise
    log_normal = (-0.5 * noise.square() - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
    return torch.tanh(u), log_normal - (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)


def simultaneous_sac_update(agent: SACAgent, batch: TensorDict, gamma: float, tau: float, target_entropy: float,
                            augment: Callable[[TensorDict], TensorDict] | None = None,
                            actor_reg: ActorRegulariser | None = None,
                            threads: TwoThreads | None = None) -> dict[str, Tensor]:
    """:func:`sac_update` with every loss taken at the parameters the update starts from (the
    simultaneous gradient steps of Haarnoja et al. 2018's Algorithm 1)::

        y   = r + γ (1 − d) [ min_i Q̄_i(s', a') − α log π_θ(a'|s') ],   a' ~ π_θ(·|s')
        L_Q = Σ_i E_{B_Q} (Q_φi(s, a) − y)²
        L_π = E_B [ α log π_θ(ã|s) − min_i Q_φi(s, ã) ] + L_reg,        ã ~ π_θ(·|s)
        L_α = −E_B [ log α · (log π_θ(ã|s) + H̄) ]

    with θ, φ, α those before this update's steps (`sac_update`'s actor sees the critics after
    theirs). The critic step (y, L_Q) and the actor and temperature steps (L_π, L_α) then share
    nothing that either writes, so with ``threads`` the actor step runs on its thread while the
    critic step runs on this one. Both noises are drawn first, here, so the numbers are the same
    with and without ``threads`` (bit for bit) and on any number of cores. Targets last:
    Q̄_i ← (1 − τ) Q̄_i + τ Q_i.
    """
    obs, action, reward, next_obs, done, discount = critic_batch(batch, augment, gamma)
    alpha = agent.log_alpha.detach().exp()
    next_noise = torch.randn(next_obs.shape[0], action.shape[-1], device=action.device)
    pi_noise = torch.randn(batch["obs"].shape[0], action.shape[-1], device=action.device)

    def target(actor: nn.Module) -> Tensor:
        with torch.no_grad():
            next_action, next_logp = tanh_normal_sample(*actor(next_obs), next_noise)
            return reward + discount * (1.0 - done) * (agent.targets(next_obs, next_action).amin(0) - alpha * next_logp)

    def critic_step(y: Tensor) -> Tensor:
        q_loss = (agent.critics(obs, action) - y).square().mean(-1).sum()  # Σ_i MSE(Q_i, y)
        _step(agent.critic_opt, q_loss)
        return q_loss.detach()

    def actor_step(critics: nn.Module) -> dict[str, Tensor]:
        return actor_alpha_step(agent, batch["obs"], alpha, target_entropy, actor_reg,
                                lambda o, a: critics(o, a).amin(0), pi_noise)

    q_loss, losses = simultaneous_steps(agent, threads, target, critic_step, actor_step)
    with torch.no_grad():
        torch._foreach_lerp_(list(agent.targets.parameters()), list(agent.critics.parameters()), tau)
    return {"q_loss": q_loss, **losses}


def simultaneous_steps(agent: nn.Module, threads: TwoThreads | None, target: Callable[[nn.Module], Tensor],
                       critic_step: Callable[[Tensor], Tensor], actor_step: Callable[[nn.Module], dict]
                       ) -> tuple[Tensor, dict]:
    """(critic_step(target(actor)), actor_step(critics)), every step reading the parameters the update
    starts from: without ``threads`` one after the other, in the order that keeps θ and φ unmoved until
    read; with them the actor step on the second thread against the snapshot critics while the critic
    step, its target from the snapshot actor, runs on this one."""
    if threads is None:
        y = target(agent.actor)
        losses = actor_step(agent.critics)
        return critic_step(y), losses
    threads.snapshot()
    future = threads.pool.submit(actor_step, threads.critics)
    try:
        q_loss = critic_step(target(threads.actor))
    finally:
        losses = future.result()
    return q_loss, losses


def crossq_update(agent: SACAgent, batch: TensorDict, gamma: float, tau: float, target_entropy: float,
                  augment: Callable[[TensorDict], TensorDict] | None = None,
                  actor_reg: ActorRegulariser | None = None, actor_step: bool = True) -> dict[str, Tensor]:
    """One CrossQ update (Bhatt et al., ICLR 2024): SAC without target networks, its critics
    batch-renormalised (`BatchRenorm`) and called once on the joint batch of (s, a) and (s', a'), so
    that their batch statistics are those of both::

        [Q_i(s, a); Q_i(s', a')] = Q_i([s; s'], [a; a']),   a' ~ π(·|s')
        y   = r + γ (1 − d) sg[ min_i Q_i(s', a') − α log π(a'|s') ]
        L_Q = Σ_i E_{B_Q} (Q_i(s, a) − y)²

    on the critic batch B_Q = augment(B), then, where ``actor_step`` (CrossQ's policy delay: every
    third update), L_π + L_reg and L_α of `sac_update` on B against the fresh critics in evaluation
    mode (their running statistics). No Polyak step (``tau`` is unused). The losses not computed in
    this update are left out of the returned dict.
    """
    obs, action, reward, next_obs, done, discount = critic_batch(batch, augment, gamma)
    alpha = agent.log_alpha.detach().exp()
    with torch.no_grad():
        next_action, next_logp = agent.policy(next_obs)[2].rsample_and_log_prob()
    q, q_next = agent.critics(torch.cat([obs, next_obs]), torch.cat([action, next_action])).split(obs.shape[0], -1)
    with torch.no_grad():
        y = reward + discount * (1.0 - done) * (q_next.amin(0) - alpha * next_logp)
    q_loss = (q - y).square().mean(-1).sum()  # Σ_i MSE(Q_i, y)
    _step(agent.critic_opt, q_loss)
    if not actor_step:
        return {"q_loss": q_loss.detach()}
    agent.critics.eval()
    try:
        losses = actor_alpha_step(agent, batch["obs"], alpha, target_entropy, actor_reg,
                                  lambda o, a: agent.critics(o, a).amin(0))
    finally:
        agent.critics.train()
    return {"q_loss": q_loss.detach(), **losses}


UPDATES = {"sequential": sac_update, "simultaneous": simultaneous_sac_update, "crossq": crossq_update}
"""SACConfig.update -> the update function."""
