"""n-step returns: each env's stream of one-step transitions becomes a stream of n-step ones.

For the transition that starts at step t of an episode::

    R_t = Σ_{j<k} γ^j r_{t+j},   s'_t = s_{t+k},   discount_t = γ^k,   done_t = terminated within k steps

with k = n, or fewer when the episode ends first (terminated: no bootstrap; truncated or cut:
bootstrap from the last successor with γ^k). The learner's target is then
y = R + discount · (1 − done) · V̄(s'). A transition leaves the window once its n steps are
known or its episode has ended, so no transition is lost or emitted twice; :meth:`flush` emits the
rest when the collector cuts its episodes (at checkpoints), so nothing is pending across a resume.
"""
from __future__ import annotations

from collections import deque

import numpy as np

FIELDS = ("obs", "action", "reward", "next_obs", "done", "discount")


class NStepReturns:
    """Per-env windows of the last ``n`` transitions; ``push`` returns the completed n-step ones."""

    def __init__(self, n_envs: int, n: int, gamma: float) -> None:
        if n < 1:
            raise ValueError(f"n-step returns need n >= 1, got {n}")
        self.n, self.gamma = int(n), float(gamma)
        self.windows: list[deque] = [deque() for _ in range(n_envs)]

    def _emit(self, window: deque, out: list, next_obs: np.ndarray, terminated: bool) -> None:
        """Pop the oldest transition with the discounted return of the window's rewards from it on."""
        ret, disc = 0.0, 1.0
        for _, _, r in window:
            ret += disc * r
            disc *= self.gamma
        obs, action, _ = window.popleft()
        out.append((obs, action, ret, next_obs, float(terminated), disc))

    def push(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray,
             terminated: np.ndarray, ended: np.ndarray) -> dict[str, np.ndarray] | None:
        """Add one collector step (rows per env; ``ended``: the episode ended there, by termination or
        truncation) and return the n-step transitions completed by it, env by env, as arrays (None: none)."""
        out: list = []
        for i, window in enumerate(self.windows):
            window.append((obs[i], action[i], float(reward[i])))
            if ended[i]:
                while window:
                    self._emit(window, out, next_obs[i], bool(terminated[i]))
            elif len(window) == self.n:
                self._emit(window, out, next_obs[i], False)
        return self._stack(out)

    def flush(self, next_obs: np.ndarray) -> dict[str, np.ndarray] | None:
        """Emit every pending transition as truncated at the envs' current observations ``next_obs``."""
        out: list = []
        for i, window in enumerate(self.windows):
            while window:
                self._emit(window, out, next_obs[i], False)
        return self._stack(out)

    @staticmethod
    def _stack(rows: list) -> dict[str, np.ndarray] | None:
        """Rows -> arrays per field (None when there are no rows)."""
        if not rows:
            return None
        return {k: np.asarray(np.stack(c) if k in ("obs", "action", "next_obs") else c, np.float32)
                for k, c in zip(FIELDS, zip(*rows))}
