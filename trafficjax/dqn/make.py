"""``make_train(config)``: the trainer a ``DQNConfig`` asks for (DQN with replay, or PQN)."""

from __future__ import annotations

import dataclasses

import optax

from trafficjax.dqn.config import DQNConfig
from trafficjax.dqn.network import QNetwork
from trafficjax.dqn.pqn import PQNTrainer
from trafficjax.dqn.train import Trainer
from trafficjax.env import SuperSegmentEnv
from trafficjax.errors import ConfigError


def make_train(config: DQNConfig) -> Trainer:
    """Build the environment, Q-network and optimiser for ``config`` (a ``PQNTrainer`` when
    ``config.algorithm == "pqn"``).

    Example:
        >>> trainer = make_train(regime_config("src", scenario="merge_2to1"))  # doctest: +SKIP
        >>> state, logs = jax.jit(jax.vmap(trainer.train))(jax.random.split(jax.random.key(0), 3))  # doctest: +SKIP
    """
    env = SuperSegmentEnv(dataclasses.replace(config.env, auto_reset=True))
    network = QNetwork(
        env.n_segments, env.n_actions, hidden=config.hidden, dueling=config.dueling, layer_norm=config.layer_norm
    )
    optimizer = optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(config.learning_rate))
    if config.algorithm == "pqn" and config.minibatches > env.n_intervals * config.num_envs:
        raise ConfigError(
            f"PQN minibatches={config.minibatches} exceeds the {env.n_intervals * config.num_envs} transitions "
            "of an episode (decisions × num_envs): use fewer minibatches or more environments"
        )
    trainer = PQNTrainer if config.algorithm == "pqn" else Trainer
    return trainer(config=config, env=env, network=network, optimizer=optimizer)
