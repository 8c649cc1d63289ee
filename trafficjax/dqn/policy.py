"""A trained DQN as a controller: ``dqn:PATH`` picks the greedy speed limit per super-segment."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from trafficjax.control.base import Controller
from trafficjax.dqn import checkpoint
from trafficjax.dqn.make import make_train


def load_params(path):
    """(trainer, params, meta) of a checkpoint."""
    meta = checkpoint.load_meta(path)
    trainer = make_train(meta["config"])
    template = jax.eval_shape(trainer.init, jax.random.key(0))
    state = checkpoint.load_state(path, template)
    return trainer, state.params, meta


def dqn_controller(path: str) -> Controller:
    """Greedy policy of the checkpoint at ``path`` (a directory or its state file)."""
    trainer, params, meta = load_params(path)
    env = trainer.env

    def init(net):
        expected = checkpoint.fingerprint(net, env.config.speeds_kmh, env.n_features, env.config.model)
        checkpoint.check_fingerprint(meta, expected, f"dqn:{path}")
        return ()

    def act(net, obs, cstate, key):
        features = env.observation(net, obs)
        action = jnp.argmax(trainer.network.apply(params, features), axis=-1)
        return env.control(net, action), cstate

    return Controller(name=f"dqn:{path}", init=init, act=act)
