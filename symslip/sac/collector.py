"""The collector: N envs stepped together with one batched policy forward, exploration noise per env.

Episodes are numbered in the order they start (env 0 first at every :meth:`Collector.restart`) and
episode k is reset with ``episode_seed(seed, k)``; an env's exploration noise is re-seeded from its
episode's seed too. A collector restarted at the same episode number therefore replays exactly,
which is what makes checkpoints (taken at restarts) resume bit-exactly with any number of envs.
The envs may live in this process or in worker processes (``symslip.sac.workers``): only env
resets and steps happen there, so both give the same transitions.
"""
from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from pink import ColoredNoiseProcess
from torch import nn

from symslip.sac.workers import EnvWorkers, LocalEnvs

EXPLORATION = ("white", "pink")
"""Exploration noise ε of a = tanh(μ + σ ε): white Gaussian (SAC's) or temporally correlated
colored noise with power spectrum 1/f^β (Eberhard et al. 2023, ``pink-noise-rl``)."""


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` of a run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


@dataclass
class Episode:
    """A finished (or cut) episode: its number, return, length and how it ended."""

    index: int
    ret: float
    length: int
    terminated: bool


@dataclass
class Batch:
    """One collector step: transitions of every env (next_obs is the true successor, not the reset obs)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    ended: np.ndarray  # the env's episode ended at this step (terminated or truncated); it was reset
    finished: list[Episode]


class Collector:
    """Steps ``envs`` in lockstep (a list of envs, or :class:`EnvWorkers`); :meth:`policy_actions`
    draws a = tanh(μ(s) + σ(s) ε) for all envs at once, :meth:`step` applies them (or
    :meth:`step_async`, then :meth:`step_wait`, to work while the workers step)."""

    def __init__(self, envs: list[gym.Env] | EnvWorkers, seed: int, exploration: str = "white",
                 noise_beta: float = 1.0, noise_horizon: int = 1000) -> None:
        if exploration not in EXPLORATION:
            raise ValueError(f"unknown exploration {exploration!r}; valid: {', '.join(map(repr, EXPLORATION))}")
        self.envs = envs if isinstance(envs, EnvWorkers) else LocalEnvs(envs)
        self.seed, self.exploration = seed, exploration
        self.noise_beta, self.noise_horizon = float(noise_beta), int(noise_horizon)
        n = len(self.envs)
        self.act_dim = self.envs.action_space.shape[0]
        self.obs = np.zeros((n, self.envs.observation_space.shape[0]), np.float32)
        self.index = np.zeros(n, int)
        self.ret = np.zeros(n)
        self.length = np.zeros(n, int)
        self.noise: list[ColoredNoiseProcess | None] = [None] * n
        self.next_episode = 0
        self._actions: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.envs)

    def _start(self, indices: list[int]) -> None:
        """Reset envs ``indices`` (in env order) into the next episodes, numbered in that order."""
        episodes = range(self.next_episode, self.next_episode + len(indices))
        self.next_episode += len(indices)
        seeds = [episode_seed(self.seed, k) for k in episodes]
        self.obs[indices] = self.envs.reset(indices, seeds)
        for i, k, s in zip(indices, episodes, seeds):
            self.index[i], self.ret[i], self.length[i] = k, 0.0, 0
            if self.exploration == "pink":
                self.noise[i] = ColoredNoiseProcess(self.noise_beta, (self.act_dim, self.noise_horizon),
                                                    rng=np.random.default_rng(s))

    def cut(self) -> list[Episode]:
        """End every running episode that has begun (as a time limit would: ``terminated=False``)."""
        cut = [Episode(int(self.index[i]), float(self.ret[i]), int(self.length[i]), False)
               for i in range(len(self)) if self.length[i] > 0]
        self.length[:] = 0
        return cut

    def restart(self, next_episode: int) -> None:
        """Start episodes ``next_episode``, ``next_episode + 1``, … in env order (after :meth:`cut`)."""
        self.next_episode = next_episode
        self._start(list(range(len(self))))

    def set_task(self, **settings) -> None:
        """Change every env's task (``env.unwrapped.set_<name>(value)`` per setting, e.g. the bound's
        ``epsilon``), in time for the next step."""
        self.envs.set_task(**settings)

    def epsilon_noise(self) -> torch.Tensor:
        """ε for every env: torch's N(0, 1) (white) or each env's colored-noise process (pink)."""
        if self.exploration == "white":
            return torch.randn(len(self), self.act_dim)
        return torch.as_tensor(np.stack([n.sample() for n in self.noise]), dtype=torch.float32)

    @torch.no_grad()
    def policy_actions(self, actor: nn.Module) -> np.ndarray:
        mean, log_std = actor(torch.as_tensor(self.obs))
        return torch.tanh(mean + log_std.exp() * self.epsilon_noise()).numpy()

    def step_async(self, actions: np.ndarray) -> None:
        """Start applying ``actions`` (N, act_dim); :meth:`step_wait` gives the transitions."""
        self._actions = np.asarray(actions, np.float32)
        self.envs.step_async(actions)

    def step_wait(self) -> Batch:
        """The transitions of the step begun by :meth:`step_async`; finished envs are reset into
        their next episode."""
        next_obs, reward, terminated, truncated = self.envs.step_wait()
        obs, ended = self.obs, terminated | truncated
        self.obs = next_obs.copy()
        self.ret += reward
        self.length += 1
        finished = [Episode(int(self.index[i]), float(self.ret[i]), int(self.length[i]), bool(terminated[i]))
                    for i in np.flatnonzero(ended)]
        if finished:
            self._start(np.flatnonzero(ended).tolist())
        return Batch(obs, self._actions, reward.astype(np.float32), next_obs, terminated, ended, finished)

    def step(self, actions: np.ndarray) -> Batch:
        """Apply ``actions`` (N, act_dim): :meth:`step_async` then :meth:`step_wait`."""
        self.step_async(actions)
        return self.step_wait()

    def close(self) -> None:
        self.envs.close()
