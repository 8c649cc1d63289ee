"""PQN: parallel Q-learning with λ-returns, no replay buffer and no target network (Gallici et
al. 2024, "Simplifying deep temporal difference learning"), behind the DQN trainer's interface.

Each training episode runs one whole episode of every parallel environment with the current
network (ε-greedy, in lockstep), computes Peng's Q(λ) returns per super-segment backwards over
it, and then takes ``epochs`` passes of ``minibatches`` gradient steps over its T·B transitions.
The many parallel environments decorrelate the data, the job a replay buffer does for DQN.
"""

from __future__ import annotations

import dataclasses

import jax

from trafficjax.dqn.train import EpisodeLog, Trainer, TrainState, episode_log, regression_loss
from trafficjax.errors import ConfigError


def lambda_returns(reward, q_next_max, gamma: float, lam: float) -> jax.Array:
    """Peng's Q(λ) targets over one episode, (T, ...) arrays:
    G_t = r_t + γ·(λ·G_{t+1} + (1 − λ)·max_a Q(o_{t+1}, a)), bootstrapping from max_a Q of the
    final observation at the last step (episodes end by the time limit only)."""

    def back(g_next, xs):
        r, q = xs
        g = r + gamma * (lam * g_next + (1.0 - lam) * q)
        return g, g

    _, returns = jax.lax.scan(back, q_next_max[-1], (reward, q_next_max), reverse=True)
    return returns


@dataclasses.dataclass(frozen=True, eq=False)
class PQNTrainer(Trainer):
    """``Trainer`` on Q(λ) targets (``config``: a ``PQNConfig``); its state is the plain
    ``TrainState``, with no replay buffer and no target network."""

    def __post_init__(self):
        transitions = self.env.n_intervals * self.config.num_envs
        if self.config.minibatches > transitions:
            raise ConfigError(
                f"PQN minibatches={self.config.minibatches} exceeds the {transitions} transitions "
                "of an episode (decisions × num_envs): use fewer minibatches or more environments"
            )

    def _gradient_step(self, state: TrainState, batch):
        obs, action, target = batch
        loss, grads = jax.value_and_grad(regression_loss, argnums=1)(
            self.network.apply, state.params, obs, action, target, self.config.value_decomposition
        )
        params, opt_state = self._apply(state, grads)
        return state.replace(params=params, opt_state=opt_state, grad_steps=state.grad_steps + 1), loss

    def run_episode(self, state: TrainState) -> tuple[TrainState, EpisodeLog]:
        """Collect one episode of every environment, then fit the Q(λ) targets."""
        cfg, steps = self.config, self.steps_per_episode
        key, k_roll, k_learn = jax.random.split(state.key, 3)

        def collect(s, k):
            k_act, k_env = jax.random.split(k)
            stepped, action, eps, info = self._act(s, k_act, k_env)
            return stepped, ((s.obs, action, info["reward_per_segment"], info["final_obs"]), eps, info)

        state, (rollout, eps, info) = jax.lax.scan(collect, state, jax.random.split(k_roll, steps))
        obs, action, reward, next_obs = rollout  # (T, B, ...)
        q_next_max = self.network.apply(state.params, next_obs).max(axis=-1)  # (T, B, G)
        returns = lambda_returns(reward, q_next_max, cfg.gamma, cfg.td_lambda)
        data = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), (obs, action, returns))
        size = steps * cfg.num_envs // cfg.minibatches

        def epoch(s, k):
            order = jax.random.permutation(k, steps * cfg.num_envs)[: size * cfg.minibatches]
            batches = jax.tree.map(lambda x: x[order].reshape(cfg.minibatches, size, *x.shape[1:]), data)
            return jax.lax.scan(self._gradient_step, s, batches)

        state, losses = jax.lax.scan(epoch, state, jax.random.split(k_learn, cfg.epochs))
        return state.replace(key=key), episode_log(losses, eps[-1], info)
