"""PQN: Q(λ) targets by hand, one episode's updates, checkpoint round trip, training beats random."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trafficjax as tj
from trafficjax.dqn import DQNConfig, checkpoint, make_train
from trafficjax.dqn.pqn import PQNTrainer, lambda_returns
from trafficjax.env import EnvConfig
from trafficjax.errors import ConfigError


def test_lambda_returns_by_hand():
    r, q = jnp.array([1.0, 2.0, 3.0]), jnp.array([10.0, 20.0, 30.0])  # q_t = max_a Q(o_{t+1}, a)
    # G2 = 3 + .5·30 = 18; G1 = 2 + .5·(.5·18 + .5·20) = 11.5; G0 = 1 + .5·(.5·11.5 + .5·10) = 6.375
    np.testing.assert_allclose(lambda_returns(r, q, 0.5, 0.5), [6.375, 11.5, 18.0])
    np.testing.assert_allclose(lambda_returns(r, q, 0.5, 0.0), r + 0.5 * q)  # one-step Q-learning
    np.testing.assert_allclose(lambda_returns(r, q, 0.5, 1.0)[0], 1 + 0.5 * (2 + 0.5 * (3 + 0.5 * 30)))


def pqn_config(**kw):
    env = EnvConfig(scenario="merge_2to1", demand="high", horizon_s=600.0)
    base = dict(env=env, algorithm="pqn", layer_norm=True, num_envs=32, episodes=12, hidden=32, eps_decay=0.08)
    base.update(epochs=4, minibatches=8)
    return DQNConfig(**{**base, **kw})


def test_one_episode_takes_epochs_times_minibatches_steps_without_buffer():
    trainer = make_train(pqn_config(epochs=2, minibatches=4))
    assert isinstance(trainer, PQNTrainer)
    state = trainer.init(jax.random.key(0))
    assert state.buffer is None and state.target_params is None
    run = jax.jit(trainer.run_episode)
    after, log = run(state)
    assert int(after.grad_steps) == 8 and int(after.env_steps) == trainer.steps_per_episode
    assert int(after.env_state.interval) == 0  # every environment ended its episode and reset
    moved = jax.tree.map(lambda a, b: bool(jnp.any(a != b)), after.params, state.params)
    assert all(jax.tree.leaves(moved)) and np.isfinite(float(log.loss))
    again, _ = run(state)
    same = jax.tree.map(lambda a, b: bool(jnp.all(a == b)), again.params, after.params)
    assert all(jax.tree.leaves(same))  # same state, same result


def test_training_beats_random_and_round_trips_as_a_controller(tmp_path, greedy_beats_random):
    cfg = pqn_config()
    trainer = make_train(cfg)
    state, _ = jax.jit(trainer.train)(jax.random.key(0))
    margin = greedy_beats_random(trainer.env, lambda obs: trainer.greedy_actions(state.params, obs))
    assert margin > 0.5, margin
    net = trainer.env.default_params().net
    fp = checkpoint.fingerprint(net, cfg.env.speeds_kmh, trainer.env.n_features, "ctm")
    checkpoint.save(tmp_path, state, cfg, fingerprint=fp, regime="src", history=[{"episode": 0}])
    restored = checkpoint.load_state(tmp_path, jax.eval_shape(trainer.init, jax.random.key(1)))
    same = jax.tree.map(lambda a, b: bool(jnp.all(a == b)), restored.params, state.params)
    assert all(jax.tree.leaves(same))
    greedy = tj.simulate("merge_2to1", controller=f"dqn:{tmp_path}", seeds=2, horizon_s=600.0)
    assert greedy.measures["VEHARR"].shape == (2,)


def test_bad_pqn_settings_are_named():
    with pytest.raises(ConfigError, match="algorithm"):
        DQNConfig(algorithm="sarsa")
    with pytest.raises(ConfigError, match="td_lambda"):
        DQNConfig(td_lambda=1.5)
    with pytest.raises(ConfigError, match="minibatches=10000 exceeds"):
        make_train(pqn_config(num_envs=2, minibatches=10_000))
