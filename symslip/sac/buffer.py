"""Transition replay: a torchrl ReplayBuffer (LazyTensorStorage, seeded sampler) that checkpoints exactly."""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer


class Replay:
    """Uniform replay of (obs, action, reward, next_obs, done[, discount]) transitions.

    ``state_dict`` holds only the filled part of the storage, the writer cursor and the sampler's
    generator state, so a restored buffer samples exactly what the original would have.
    """

    def __init__(self, capacity: int, batch_size: int, seed: int) -> None:
        self.generator = torch.Generator().manual_seed(seed)
        self.rb = ReplayBuffer(storage=LazyTensorStorage(capacity), batch_size=batch_size,
                               generator=self.generator)

    def __len__(self) -> int:
        return len(self.rb)

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, done: bool) -> None:
        self.rb.add(TensorDict(obs=torch.as_tensor(obs, dtype=torch.float32),
                               action=torch.as_tensor(action, dtype=torch.float32),
                               reward=torch.tensor(reward, dtype=torch.float32),
                               next_obs=torch.as_tensor(next_obs, dtype=torch.float32),
                               done=torch.tensor(float(done))))

    def add_batch(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray,
                  done: np.ndarray, discount: np.ndarray | None = None) -> None:
        """Add N transitions at once (rows in order, as N calls of :meth:`add` would). ``discount``
        (the bootstrap factor γ^k of n-step transitions) is stored only when given; a buffer holds
        transitions of one kind."""
        f32 = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float32))  # noqa: E731
        fields = dict(obs=f32(obs), action=f32(action), reward=f32(reward), next_obs=f32(next_obs), done=f32(done))
        if discount is not None:
            fields["discount"] = f32(discount)
        self.rb.extend(TensorDict(fields, batch_size=[len(reward)]))

    def sample(self) -> TensorDict:
        return self.rb.sample()

    def state_dict(self) -> dict:
        n = len(self.rb)
        # clone: a slice is a view, and torch.save writes a view's whole storage (all `capacity` rows)
        data = self.rb.storage[:n].clone().to_dict() if n else None
        return {"data": data, "writer": self.rb.writer.state_dict(), "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        if state["data"] is not None:
            data = TensorDict(state["data"], batch_size=[len(state["data"]["reward"])])
            self.rb.extend(data)
        self.rb.writer.load_state_dict(state["writer"])
        self.generator.set_state(state["generator"])
