"""The collector: N envs stepped together with one batched policy forward, exploration noise per env.

Episodes are numbered in the order they start (env 0 first at every :meth:`Collector.restart`) and
episode k is reset with ``episode_seed(seed, k)``; an env's exploration noise is re-seeded from its
episode's seed too. A collector restarted at the same episode number therefore replays exactly,
which is what makes checkpoints (taken at restarts) resume bit-exactly with any number of envs.
"""
from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from pink import ColoredNoiseProcess
from torch import nn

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
    """Steps ``envs`` in lockstep; ``step(actor)`` draws a = tanh(μ(s) + σ(s) ε) for all envs at once."""

    def __init__(self, envs: list[gym.Env], seed: int, exploration: str = "white", noise_beta: float = 1.0,
                 noise_horizon: int = 1000) -> None:
        if exploration not in EXPLORATION:
            raise ValueError(f"unknown exploration {exploration!r}; valid: {', '.join(map(repr, EXPLORATION))}")
        if not envs:
            raise ValueError("a collector needs at least one env")
        self.envs, self.seed, self.exploration = envs, seed, exploration
        self.noise_beta, self.noise_horizon = float(noise_beta), int(noise_horizon)
        self.act_dim = envs[0].action_space.shape[0]
        self.obs = np.zeros((len(envs), envs[0].observation_space.shape[0]), np.float32)
        self.index = np.zeros(len(envs), int)
        self.ret = np.zeros(len(envs))
        self.length = np.zeros(len(envs), int)
        self.noise: list[ColoredNoiseProcess | None] = [None] * len(envs)
        self.next_episode = 0

    def __len__(self) -> int:
        return len(self.envs)

    def _start(self, i: int) -> None:
        k = self.next_episode
        self.next_episode += 1
        s = episode_seed(self.seed, k)
        self.obs[i] = self.envs[i].reset(seed=s)[0]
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
        for i in range(len(self)):
            self._start(i)

    def epsilon_noise(self) -> torch.Tensor:
        """ε for every env: torch's N(0, 1) (white) or each env's colored-noise process (pink)."""
        if self.exploration == "white":
            return torch.randn(len(self), self.act_dim)
        return torch.as_tensor(np.stack([n.sample() for n in self.noise]), dtype=torch.float32)

    @torch.no_grad()
    def policy_actions(self, actor: nn.Module) -> np.ndarray:
        mean, log_std = actor(torch.as_tensor(self.obs))
        return torch.tanh(mean + log_std.exp() * self.epsilon_noise()).numpy()

    def step(self, actions: np.ndarray) -> Batch:
        """Apply ``actions`` (N, act_dim); finished envs are reset into their next episode."""
        obs = self.obs.copy()
        next_obs = np.empty_like(obs)
        reward = np.zeros(len(self), np.float32)
        terminated = np.zeros(len(self), bool)
        ended = np.zeros(len(self), bool)
        finished = []
        for i, env in enumerate(self.envs):
            o, r, term, trunc, _ = env.step(actions[i])
            next_obs[i], reward[i], terminated[i] = o, r, term
            self.ret[i] += float(r)
            self.length[i] += 1
            self.obs[i] = o
            if term or trunc:
                ended[i] = True
                finished.append(Episode(int(self.index[i]), float(self.ret[i]), int(self.length[i]), bool(term)))
                self._start(i)
        return Batch(obs, np.asarray(actions, np.float32), reward, next_obs, terminated, ended, finished)

    def close(self) -> None:
        for env in self.envs:
            env.close()
