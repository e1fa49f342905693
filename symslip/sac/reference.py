"""The SAC update as it was before the twin critics became one `CriticEnsemble`: the reference the
equivalence tests and ``benchmarks/update_flops.py`` compare the batched update against (same
math, each critic and each target evaluated by its own calls). Not used in training."""
from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import Tensor, nn

from symslip.sac.update import (ActorRegulariser, SACAgent, _step, actor_alpha_step, assemble_agent,
                                critic_batch)


class TwoCriticAgent(nn.Module):
    """The agent before `CriticEnsemble`: actor, critics q1 q2 as two modules (``critics.0``,
    ``critics.1``), their Polyak targets, log α, one Adam per loss."""

    def __init__(self, actor: nn.Module, critic1: nn.Module, critic2: nn.Module,
                 lr: float = 3e-4, init_alpha: float = 1.0, device: torch.device | str = "cpu") -> None:
        super().__init__()
        assemble_agent(self, actor, nn.ModuleList([critic1, critic2]), lr, init_alpha, device)

    policy = SACAgent.policy  # the same actor, the same methods
    act = SACAgent.act
    optim_state_dict = SACAgent.optim_state_dict

    def load_optim_state_dict(self, state: dict) -> None:
        for name, s in state.items():
            getattr(self, name).load_state_dict(s)


def two_call_sac_update(agent: TwoCriticAgent, batch: TensorDict, gamma: float, tau: float, target_entropy: float,
               augment: Callable[[TensorDict], TensorDict] | None = None,
               actor_reg: ActorRegulariser | None = None) -> dict[str, Tensor]:
    """`symslip.sac.update.sac_update` as it was: each critic (and target) called on its own."""
    obs, action, reward, next_obs, done, discount = critic_batch(batch, augment, gamma)
    alpha = agent.log_alpha.detach().exp()

    with torch.no_grad():
        next_action, next_logp = agent.policy(next_obs)[2].rsample_and_log_prob()
        q_next = torch.min(*(q(next_obs, next_action) for q in agent.targets)) - alpha * next_logp
        y = reward + discount * (1.0 - done) * q_next
    q_loss = sum(F.mse_loss(q(obs, action), y) for q in agent.critics)
    _step(agent.critic_opt, q_loss)

    losses = actor_alpha_step(agent, batch["obs"], alpha, target_entropy, actor_reg,
                              lambda o, a: torch.min(*(q(o, a) for q in agent.critics)))
    with torch.no_grad():
        for target, param in zip(agent.targets.parameters(), agent.critics.parameters()):
            target.lerp_(param, tau)
    return {"q_loss": q_loss.detach(), **losses}
