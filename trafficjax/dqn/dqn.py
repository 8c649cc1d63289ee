"""The study's DQN: a replay buffer and a periodically copied target network (Mnih et al. 2015).

Loss (the study's, per super-segment heads): Σ_i (r_i + γ·max_a' Q̄_i(o', a') − Q_i(o, a_i))²,
Adam and global-norm clipping; after each parallel environment step the transitions of every
environment enter the ring buffer and ``updates_per_step`` sampled minibatches are fitted.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from trafficjax.dqn.buffer import ReplayBuffer, Transitions
from trafficjax.dqn.train import EpisodeLog, Trainer, TrainState, episode_log, regression_loss


def q_loss(q_taken_fn, params, target_params, batch: Transitions, gamma: float, decomposed: bool = False) -> jax.Array:
    """Mean over the batch of Σ_segments (r + γ·(1 − done)·max_a' Q̄(o', a') − Q(o, a))² (the
    study's independent heads), or with ``decomposed`` the squared error of the sums over
    segments, Q(o, a) = Σ_i Q_i(o, a_i) against Σ_i r_i (value decomposition networks, Sunehag
    et al. 2018)."""
    q_next = q_taken_fn(target_params, batch.next_obs).max(axis=-1)
    not_done = 1.0 - batch.terminated.astype(jnp.float32)[:, None]
    target = batch.reward + gamma * not_done * q_next
    return regression_loss(q_taken_fn, params, batch.obs, batch.action, target, decomposed)


@struct.dataclass
class DQNState(TrainState):
    """``TrainState`` plus the target network's weights and the replay buffer."""

    target_params: Any
    buffer: ReplayBuffer


@dataclasses.dataclass(frozen=True, eq=False)
class DQNTrainer(Trainer):
    """``Trainer`` with experience replay and a target network (``config``: a ``DQNConfig``)."""

    def init(self, key: jax.Array) -> DQNState:
        start = self._start(key)
        buffer = ReplayBuffer.create(self.config.buffer_size, self.env.obs_size, self.env.n_segments)
        return DQNState(**start, target_params=start["params"], buffer=buffer)

    def _update(self, state: DQNState, key) -> tuple[DQNState, jax.Array]:
        """One gradient step on a sampled minibatch once the buffer holds ``learning_starts``
        transitions (before that, nothing changes), and the target copy every ``target_every``."""
        cfg = self.config
        batch = state.buffer.sample(key, cfg.batch_size)
        loss, grads = jax.value_and_grad(q_loss, argnums=1)(
            self.network.apply, state.params, state.target_params, batch, cfg.gamma, cfg.value_decomposition
        )
        params, opt_state = self._apply(state, grads)
        ready = state.buffer.size >= cfg.learning_starts
        keep = lambda new, old: jax.tree.map(lambda n, o: jnp.where(ready, n, o), new, old)  # noqa: E731
        grad_steps = state.grad_steps + ready.astype(jnp.int32)
        copy = ready & (grad_steps % cfg.target_every == 0)
        target = jax.tree.map(lambda p, t: jnp.where(copy, p, t), params, state.target_params)
        state = state.replace(
            params=keep(params, state.params),
            opt_state=keep(opt_state, state.opt_state),
            target_params=target,
            grad_steps=grad_steps,
        )
        return state, jnp.where(ready, loss, jnp.nan)

    def _env_step(self, state: DQNState, _):
        cfg = self.config
        key, k_act, k_env, k_learn = jax.random.split(state.key, 4)
        stepped, action, eps, info = self._act(state, k_act, k_env)
        buffer = state.buffer.add(
            Transitions(
                obs=state.obs,
                action=action,
                reward=info["reward_per_segment"],
                next_obs=info["final_obs"],
                terminated=info["terminated"],
            )
        )
        state = stepped.replace(buffer=buffer, key=key)
        state, losses = jax.lax.scan(self._update, state, jax.random.split(k_learn, cfg.updates_per_step))
        return state, (losses.mean(), eps, info)

    def run_episode(self, state: DQNState) -> tuple[DQNState, EpisodeLog]:
        """One training episode of every parallel environment (they run in lockstep)."""
        state, (loss, eps, info) = jax.lax.scan(self._env_step, state, None, length=self.steps_per_episode)
        return state, episode_log(loss, eps[-1], info)
