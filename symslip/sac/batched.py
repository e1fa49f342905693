"""N seeds' SAC agents as one, and SAC's update for all of them in one batched forward and backward.

`BatchedAgent` stacks N :class:`SACAgent`\\ s of one architecture along a leading seed dimension: the
actors are one `ActorEnsemble` (N members), the twin critics and their targets one `CriticEnsemble`
each (2N members, seed-major: seed i's critics are members 2i and 2i + 1), log α a vector (N,), and
there is one fused Adam per loss over the stacked tensors. Adam is elementwise and every loss is the
sum over the seeds of that seed's own loss, so each seed's slice moves as its own agent's Adam would
move it (to float round-off of the batched matmuls): no seed's numbers depend on another's.
`BatchedAgent.write_back` copies the stacked parameters and Adam moments back into the N agents, in
their own format (their checkpoints are a single run's).
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict
from torch import Tensor, nn

from symslip.nets.ensemble import ActorEnsemble, CriticEnsemble, Ensemble
from symslip.sac.update import (ActorRegulariser, SACAgent, TwoThreads, _step, simultaneous_steps,
                                 tanh_normal_sample)

Moments = dict[str, dict[str, Tensor]]
"""An Adam's state by moment (``step``, ``exp_avg``, ``exp_avg_sq``), then by parameter name."""


def _moments(opt: torch.optim.Optimizer, named: Sequence[tuple[str, Tensor]]) -> Moments:
    """``opt``'s state of the parameters ``named`` ({} before its first step)."""
    out: Moments = {}
    for name, param in named:
        for key, value in opt.state.get(param, {}).items():
            out.setdefault(key, {})[name] = value
    return out


def _set_moments(opt: torch.optim.Optimizer, named: Sequence[tuple[str, Tensor]], moments: Moments) -> None:
    for name, param in named:
        if moments:
            opt.state[param] = {key: by_name[name].detach().clone() for key, by_name in moments.items()}


def _stack_moments(ensemble: Ensemble, members: Sequence[Moments]) -> Moments:
    """The ensemble's moments from its members' (the step counts must agree: the seeds step together)."""
    if not members[0]:
        return {}
    out: Moments = {}
    for key in members[0]:
        if key == "step":
            steps = {float(t) for m in members for t in m[key].values()}
            if len(steps) != 1:
                raise ValueError(f"the seeds' optimizers have taken different numbers of steps: {sorted(steps)}")
            first = next(iter(members[0][key].values()))
            out[key] = {name: first for name, _ in ensemble.named_parameters()}
        else:
            out[key] = ensemble.stack_state_dicts([m[key] for m in members], [n for n, _ in ensemble.named_parameters()])
    return out


def _member_moments(ensemble: Ensemble, moments: Moments, i: int) -> Moments:
    out: Moments = {}
    for key, by_name in moments.items():
        if key == "step":
            first = next(iter(by_name.values()))
            out[key] = {name: first for name in ensemble.member_parameter_names()}
        else:
            out[key] = ensemble.member_state_dict(by_name, i)
    return out


def _seed_critics(ensemble: CriticEnsemble, states: Sequence[dict[str, Tensor]], i: int) -> dict[str, Tensor]:
    """Seed i's twin-critic ensemble state from the 2N members' states."""
    return ensemble.stack_state_dicts([states[2 * i], states[2 * i + 1]])


class BatchedAgent(nn.Module):
    """The N agents ``agents`` (one architecture, one configuration) stacked; see the module docstring.
    Their current parameters and optimizer states are copied in."""

    def __init__(self, agents: Sequence[SACAgent], lr: float, adam_beta1: float = 0.9) -> None:
        super().__init__()
        if any(a.targets is None for a in agents):
            raise ValueError("the batched update needs target critics (update 'sequential' or 'simultaneous')")
        self.n = len(agents)
        device = agents[0].log_alpha.device
        self.actor = ActorEnsemble([a.actor for a in agents]).to(device)
        self.critics = CriticEnsemble([c for a in agents for c in a.critics.unstack()]).to(device)
        self.targets = CriticEnsemble([c for a in agents for c in a.targets.unstack()]).to(device).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.stack([a.log_alpha.detach() for a in agents]).clone())
        adam = {"lr": lr, "betas": (adam_beta1, 0.999), "fused": True}
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), **adam)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), **adam)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], **adam)
        _set_moments(self.actor_opt, list(self.actor.named_parameters()), _stack_moments(
            self.actor, [_moments(a.actor_opt, list(a.actor.named_parameters())) for a in agents]))
        critic_members = []
        for a in agents:
            seed = _moments(a.critic_opt, list(a.critics.named_parameters()))
            critic_members += [_member_moments(a.critics, seed, j) for j in range(a.critics.k)]
        _set_moments(self.critic_opt, list(self.critics.named_parameters()),
                     _stack_moments(self.critics, critic_members))
        alpha = [_moments(a.alpha_opt, [("log_alpha", a.log_alpha)]) for a in agents]
        if alpha[0]:
            _set_moments(self.alpha_opt, [("log_alpha", self.log_alpha)], {
                key: {"log_alpha": alpha[0][key]["log_alpha"] if key == "step"
                      else torch.stack([m[key]["log_alpha"] for m in alpha])} for key in alpha[0]})

    @torch.no_grad()
    def write_back(self, agents: Sequence[SACAgent], actors_only: bool = False) -> None:
        """Copy seed i's slice into ``agents[i]``: its actor, and unless ``actors_only`` its critics,
        targets, log α and the three Adams' moments."""
        actors = self.actor.unstack_state_dicts()
        for agent, state in zip(agents, actors):
            agent.actor.load_state_dict(state)
        if actors_only:
            return
        critics, targets = self.critics.unstack_state_dicts(), self.targets.unstack_state_dicts()
        actor_m = _moments(self.actor_opt, list(self.actor.named_parameters()))
        critic_m = _moments(self.critic_opt, list(self.critics.named_parameters()))
        alpha_m = _moments(self.alpha_opt, [("log_alpha", self.log_alpha)])
        critic_members = [_member_moments(self.critics, critic_m, j) for j in range(2 * self.n)] if critic_m else []
        for i, agent in enumerate(agents):
            agent.critics.load_state_dict(_seed_critics(agent.critics, critics, i))
            agent.targets.load_state_dict(_seed_critics(agent.targets, targets, i))
            agent.log_alpha.copy_(self.log_alpha[i])
            if not actor_m:
                continue
            _set_moments(agent.actor_opt, list(agent.actor.named_parameters()),
                         _member_moments(self.actor, actor_m, i))
            _set_moments(agent.critic_opt, list(agent.critics.named_parameters()), {
                key: _seed_critics(agent.critics, [m[key] for m in critic_members], i) if key != "step"
                else {name: next(iter(critic_m["step"].values())) for name, _ in agent.critics.named_parameters()}
                for key in critic_m})
            _set_moments(agent.alpha_opt, [("log_alpha", agent.log_alpha)], {
                key: {"log_alpha": value["log_alpha"] if key == "step" else value["log_alpha"][i]}
                for key, value in alpha_m.items()})

    def twin_q(self, critics: CriticEnsemble, obs: Tensor, action: Tensor) -> Tensor:
        """Q of seed i's twin critics on seed i's batch: obs (N, B, ·), action (N, B, ·) -> (N, 2, B)."""
        return critics(obs.repeat_interleave(2, 0), action.repeat_interleave(2, 0)).view(self.n, 2, -1)


def batched_sac_update(agent: BatchedAgent, batch: TensorDict, critic: TensorDict, noise: tuple[Tensor, Tensor],
                       gamma: float, tau: float, target_entropy: float, actor_reg: ActorRegulariser | None = None,
                       simultaneous: bool = True, threads: TwoThreads | None = None) -> dict[str, Tensor]:
    """One SAC update of every seed i at once (batch (N, B), critic batch (N, B_Q) = each seed's
    augmented batch or the batch itself, ``noise`` = (ε', ε) each seed's draws, (N, B_Q, a), (N, B, a)):

        y_i   = r + γ (1 − d) [ min_j Q̄_ij(s', a') − α_i log π_i(a'|s') ],   a' = tanh(μ_i(s') + σ_i(s') ε')
        L_Q   = Σ_i Σ_j E_{B_Q,i} (Q_ij(s, a) − y_i)²
        L_π   = Σ_i { E_{B,i} [ α_i log π_i(ã|s) − min_j Q_ij(s, ã) ] + L_reg,i },   ã = tanh(μ_i(s) + σ_i(s) ε)
        L_α   = −Σ_i E_{B,i} [ log α_i (log π_i(ã|s) + H̄) ]
        Q̄_ij ← (1 − τ) Q̄_ij + τ Q_ij

    (n-step batches: the batch's ``discount`` γ^k replaces γ.) ``simultaneous``: every loss at the
    update's starting parameters (:func:`symslip.sac.update.simultaneous_sac_update`; with ``threads``
    the actor step runs on the second thread), else the actor step after the critic step
    (:func:`symslip.sac.update.sac_update`). Each sum's terms are one seed's, so its gradient in seed i's
    slice is seed i's alone. Returns per-seed (N,) detached losses, α and entropy estimates."""
    obs, action, reward, next_obs, done = (critic[k] for k in ("obs", "action", "reward", "next_obs", "done"))
    discount = critic["discount"] if "discount" in critic.keys() else gamma
    alpha = agent.log_alpha.detach().exp().unsqueeze(-1)  # (N, 1)
    next_noise, pi_noise = noise

    def target(actor: nn.Module) -> Tensor:
        with torch.no_grad():
            next_action, next_logp = tanh_normal_sample(*actor(next_obs), next_noise)
            q_next = agent.twin_q(agent.targets, next_obs, next_action).amin(1) - alpha * next_logp
            return reward + discount * (1.0 - done) * q_next

    def critic_step(y: Tensor) -> Tensor:
        q_loss = (agent.twin_q(agent.critics, obs, action) - y.unsqueeze(1)).square().mean(-1).sum(1)  # (N,)
        _step(agent.critic_opt, q_loss.sum())
        return q_loss.detach()

    def actor_step(critics: CriticEnsemble) -> dict[str, Tensor]:
        s = batch["obs"]
        mean, log_std = agent.actor(s)
        pi_action, logp = tanh_normal_sample(mean, log_std, pi_noise)
        actor_loss = (alpha * logp - agent.twin_q(critics, s, pi_action).amin(1)).mean(-1)  # (N,)
        reg = actor_reg(agent.actor, s, mean, log_std) if actor_reg is not None else actor_loss.new_zeros(agent.n)
        _step(agent.actor_opt, (actor_loss + reg).sum(), list(agent.actor.parameters()))
        alpha_loss = -(agent.log_alpha.unsqueeze(-1) * (logp.detach() + target_entropy)).mean(-1)  # (N,)
        _step(agent.alpha_opt, alpha_loss.sum())
        return {"actor_loss": actor_loss.detach(), "sym_loss": reg.detach(), "alpha_loss": alpha_loss.detach(),
                "alpha": alpha.squeeze(-1), "entropy": -logp.detach().mean(-1)}

    if simultaneous:
        q_loss, losses = simultaneous_steps(agent, threads, target, critic_step, actor_step)
    else:
        q_loss = critic_step(target(agent.actor))
        losses = actor_step(agent.critics)
    with torch.no_grad():
        torch._foreach_lerp_(list(agent.targets.parameters()), list(agent.critics.parameters()), tau)
    return {"q_loss": q_loss, **losses}

