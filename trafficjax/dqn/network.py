"""Q-network: two hidden layers over the observation, one head of |speeds| values per super-segment."""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp


class QNetwork(nn.Module):
    """Q(o) → (G, A): per-super-segment action values (optionally dueling, Wang et al. 2016, and
    with layer normalisation before each ReLU, which PQN relies on: Gallici et al. 2024)."""

    n_segments: int
    n_actions: int
    hidden: int = 144
    dueling: bool = False
    layer_norm: bool = False

    @nn.compact
    def __call__(self, obs: jnp.ndarray) -> jnp.ndarray:
        x = obs
        for _ in range(2):
            x = nn.Dense(self.hidden)(x)
            x = nn.relu(nn.LayerNorm()(x) if self.layer_norm else x)
        q = nn.Dense(self.n_segments * self.n_actions)(x).reshape(*obs.shape[:-1], self.n_segments, self.n_actions)
        if self.dueling:
            value = nn.Dense(self.n_segments)(x)[..., None]
            q = value + q - q.mean(axis=-1, keepdims=True)
        return q
