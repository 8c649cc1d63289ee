"""The self-regulating-cars environment: super-segment speed control, functional (gymnax-style).

Contract (per decision, every ``control_interval_s``, default 60 s):

- observation (G·F,) float32 in [0, 1]: per super-segment, density / jam density, mean speed /
  free speed, mean gap / 1 km, inflow / capacity, outflow / capacity (F = 5), and with
  ``include_lanes`` the lane count / 4 (F = 6), averaged over the super-segment's cells.
- action (G,) int: index into ``speeds_kmh`` per super-segment, applied with ``compliance``.
- reward: per super-segment r_i = −α_d·[ρ_i/ρ_J > ρ*_i] + β_v·v_i/v_free (+ β_q·q_out,i/Q_i with
  ``flow_weight``, our extension, 0 by default); the step reward is
  Σ_i r_i and ``info["reward_per_segment"]`` holds the vector. ρ* defaults to each
  super-segment's critical density over jam density (the study's "stay below critical"); a
  number (e.g. the study's 0.3) sets it for all.
- episode: ``horizon_s`` of simulated time; it ends by time only, so ``terminated`` is always
  False and ``truncated`` is True at the last decision. With ``auto_reset`` the state is reset
  inside ``step`` and ``info["final_obs"]`` keeps the last observation of the old episode.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from trafficjax import metrics
from trafficjax.control.base import Control
from trafficjax.errors import ConfigError
from trafficjax.model import get_model
from trafficjax.network import Demand, Network
from trafficjax.observe import Observation, initial_observation, segment_features
from trafficjax.rollout import BATCH_AXIS, n_intervals, n_steps, run_interval, split_over_devices
from trafficjax.scenario.load import load_scenario


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Everything that fixes an environment's shapes and rules (hashable, static)."""

    scenario: str = "mainz_a60"
    model: str = "ctm"
    demand: str | None = None  # pattern; the scenario's default if None
    horizon_s: float = 2500.0
    speeds_kmh: tuple[float, ...] = (30.0, 45.0, 60.0)
    compliance: float = 1.0
    density_threshold: float | None = None  # ρ* on ρ/ρ_J; None = each segment's critical
    density_penalty: float = 1.0  # α_d
    speed_weight: float = 0.2  # β_v on v / v_free
    flow_weight: float = 0.0  # β_q on outflow / capacity (our extension; 0 = the study's reward)
    exit_weight: float = 0.0  # β_x on network exit flow / exit capacity, in every segment's reward (ours)
    reward_sharing: float = 0.0  # λ: r_i ← (1 − λ)·r_i + λ·mean_j r_j (our extension; 0 = the study's)
    include_lanes: bool = False
    auto_reset: bool = True

    def __post_init__(self):
        if not self.speeds_kmh or any(not v > 0 for v in self.speeds_kmh):
            raise ConfigError(f"speeds_kmh must be a non-empty set of positive speeds, got {self.speeds_kmh}")
        if not 0.0 <= self.compliance <= 1.0:
            raise ConfigError(f"compliance must be in [0, 1], got {self.compliance}")
        if self.density_threshold is not None and not 0 < self.density_threshold <= 1:
            raise ConfigError(f"density_threshold is ρ*/ρ_J in (0, 1], got {self.density_threshold}")
        if not 0.0 <= self.reward_sharing <= 1.0:
            raise ConfigError(f"reward_sharing is a share in [0, 1], got {self.reward_sharing}")


@struct.dataclass
class EnvParams:
    """Dynamic inputs an experiment may vmap over: the network parameters and the demand."""

    net: Network
    demand: Demand


@struct.dataclass
class EnvState:
    model_state: object
    acc: metrics.Accumulators
    obs: Observation
    knots_vph: jax.Array  # (O, K) this episode's sampled demand knots
    k_arrivals: jax.Array  # key for Poisson arrivals
    interval: jax.Array  # () decisions taken so far
    episode_return: jax.Array  # ()


def _segment_sum(net: Network, values):
    g = net.topo.n_groups
    return jax.ops.segment_sum(values, net.topo.cell_group, num_segments=g + 1)[:g]


class SuperSegmentEnv:
    """Functional environment: ``reset(key, params)`` and ``step(key, state, action, params)``."""

    def __init__(self, config: EnvConfig = EnvConfig()):
        self.config = config
        self.scenario = load_scenario(config.scenario)
        self.model = get_model(config.model)
        self._net = self.model.build_network(self.scenario).replace(compliance=jnp.float32(config.compliance))
        self._demand = self.scenario.demand(config.demand)
        self.n_intervals = n_intervals(self._net, config.horizon_s)
        self._total_steps = n_steps(self._net, config.horizon_s)
        self.speeds = jnp.asarray(config.speeds_kmh, jnp.float32)

    # --- shapes -------------------------------------------------------------------------
    @property
    def n_segments(self) -> int:
        return self._net.topo.n_groups

    @property
    def n_features(self) -> int:
        return 6 if self.config.include_lanes else 5

    @property
    def n_actions(self) -> int:
        return len(self.config.speeds_kmh)

    @property
    def obs_size(self) -> int:
        return self.n_segments * self.n_features

    def default_params(self) -> EnvParams:
        return EnvParams(net=self._net, demand=self._demand)

    # --- observation and reward ---------------------------------------------------------
    def _segment_constants(self, net: Network):
        lane_km = net.length_km * net.lanes
        weight = _segment_sum(net, lane_km)
        jam = _segment_sum(net, net.jam_density_vpkmpl * lane_km) / weight
        free = _segment_sum(net, jnp.minimum(net.free_speed_kmh, net.posted_limit_kmh) * lane_km) / weight
        crit = _segment_sum(net, net.critical_density_vpkmpl * lane_km) / weight
        count = _segment_sum(net, jnp.ones_like(lane_km))
        capacity = _segment_sum(net, net.capacity_vphpl * net.lanes) / count
        lanes = _segment_sum(net, net.lanes * net.length_km) / _segment_sum(net, net.length_km)
        return jam, free, crit, capacity, lanes

    def features(self, net: Network, obs: Observation) -> jax.Array:
        """Normalised super-segment features (G, F), each in [0, 1]."""
        raw = segment_features(net, obs)
        jam, free, _, capacity, lanes = self._segment_constants(net)
        cols = [raw[:, 0] / jam, raw[:, 1] / free, raw[:, 2] / 1000.0, raw[:, 3] / capacity, raw[:, 4] / capacity]
        if self.config.include_lanes:
            cols.append(lanes / 4.0)
        return jnp.clip(jnp.stack(cols, axis=-1), 0.0, 1.0)

    def observation(self, net: Network, obs: Observation) -> jax.Array:
        return self.features(net, obs).reshape(-1)

    def exit_share(self, net: Network, obs: Observation) -> jax.Array:
        """Vehicles leaving the network over the interval (veh/h) over the exit cells' capacity."""
        cells = net.topo.destination_cell
        capacity = jnp.sum(net.capacity_vphpl[cells] * net.lanes[cells])
        return jnp.sum(obs.outflow_vph[cells]) / capacity

    def reward(self, net: Network, obs: Observation) -> jax.Array:
        """Per-segment reward (G,): −α_d·[ρ/ρ_J > ρ*] + β_v·v/v_free (the study's reward)
        + β_q·outflow/capacity + β_x·network exit flow/exit capacity (``flow_weight``,
        ``exit_weight``: our throughput terms, off by default), then a share λ of the network mean
        mixed into each (``reward_sharing``; the sum over segments is unchanged)."""
        feats = self.features(net, obs)
        jam, _, crit, _, _ = self._segment_constants(net)
        threshold = crit / jam if self.config.density_threshold is None else self.config.density_threshold
        over = (feats[:, 0] > threshold).astype(jnp.float32)
        cfg = self.config
        own = -cfg.density_penalty * over + cfg.speed_weight * feats[:, 1] + cfg.flow_weight * feats[:, 4]
        if cfg.exit_weight:
            own = own + cfg.exit_weight * self.exit_share(net, obs)
        return (1.0 - cfg.reward_sharing) * own + cfg.reward_sharing * own.mean()

    # --- dynamics -------------------------------------------------------------------------
    def reset(self, key: jax.Array, params: EnvParams | None = None):
        """Start an episode: empty network, demand knots sampled from ``key``."""
        params = params or self.default_params()
        k_demand, k_arrivals = jax.random.split(key)
        model_state = self.model.init_state(params.net)
        obs = initial_observation(params.net, model_state.vehicles, model_state.queue_veh)
        state = EnvState(
            model_state=model_state,
            acc=metrics.Accumulators.zeros(),
            obs=obs,
            knots_vph=params.demand.sample(k_demand),
            k_arrivals=k_arrivals,
            interval=jnp.zeros((), jnp.int32),
            episode_return=jnp.zeros((), jnp.float32),
        )
        return self.observation(params.net, obs), state

    def control(self, net: Network, action: jax.Array) -> Control:
        """Speed limits (G,) from action indices; signals stay green."""
        return Control.free(net).replace(speed_limit_kmh=self.speeds[action])

    def _simulate(self, params: EnvParams, state: EnvState, control: Control):
        """One control interval of the model under ``control``: (model state, sums, observation)."""
        model_state, acc, obs, _ = run_interval(
            self.model,
            params.net,
            params.demand,
            state.knots_vph,
            state.k_arrivals,
            state.model_state,
            state.acc,
            control,
            state.interval,
            self._total_steps,
        )
        return model_state, acc, obs

    def _advance(self, state: EnvState, model_state, acc, obs, per_segment, done, next_obs):
        """The state after a decision and the ``info`` both step functions return."""
        reward = per_segment.sum(axis=-1)
        stepped = state.replace(
            model_state=model_state,
            acc=acc,
            obs=obs,
            interval=state.interval + 1,
            episode_return=state.episode_return + reward,
        )
        info = {
            "reward_per_segment": per_segment,
            "terminated": jnp.zeros_like(done),
            "truncated": done,
            "final_obs": next_obs,
            "episode_return": stepped.episode_return,
            "measures": metrics.finalize(acc, model_state.vehicles, model_state.queue_veh),
        }
        return stepped, info

    def step(self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams | None = None):
        """Apply one decision for one control interval; returns (obs, state, reward, done, info)."""
        params = params or self.default_params()
        net = params.net
        model_state, acc, obs = self._simulate(params, state, self.control(net, action))
        per_segment = self.reward(net, obs)
        reward = per_segment.sum()
        done = state.interval + 1 >= self.n_intervals
        next_obs = self.observation(net, obs)
        stepped, info = self._advance(state, model_state, acc, obs, per_segment, done, next_obs)
        if self.config.auto_reset:
            reset_obs, reset_state = self.reset(key, params)
            stepped = jax.tree.map(lambda r, s: jnp.where(done, r, s), reset_state, stepped)
            next_obs = jnp.where(done, reset_obs, next_obs)
        return next_obs, stepped, reward, done, info

    # --- a batch in lockstep, episodes on the last axis (training and the vector env) ------
    # The CTM vectorises over a trailing episode axis (Model.batch_last) several times faster
    # than over a leading vmap axis, so a batch of B environments that start together keeps its
    # model arrays (C, B) and shares one decision counter; observations and actions are (B, ·).

    def _obs_axes(self, obs: Observation):
        return jax.tree.map(lambda _: -1, obs).replace(time_s=None)

    def reset_batch(self, keys: jax.Array, params: EnvParams | None = None):
        """Start B episodes at once: ``keys`` (B,) → observations (B, D) and a batched state.

        Environment i matches ``reset(keys[i])`` exactly."""
        params = params or self.default_params()
        b = keys.shape[0]
        k_demand, k_arrivals = jax.vmap(lambda k: tuple(jax.random.split(k)))(keys)
        init = self.model.init_state(params.net)
        model_state = jax.tree.map(lambda x: jnp.broadcast_to(x[..., None], (*x.shape, b)), init)
        obs = initial_observation(params.net, model_state.vehicles, model_state.queue_veh)
        state = EnvState(
            model_state=model_state,
            acc=metrics.Accumulators.zeros((b,)),
            obs=obs,
            knots_vph=jax.vmap(params.demand.sample, out_axes=-1)(k_demand),
            k_arrivals=k_arrivals,
            interval=jnp.zeros((), jnp.int32),
            episode_return=jnp.zeros((b,), jnp.float32),
        )
        observe_all = jax.vmap(self.observation, in_axes=(None, self._obs_axes(obs)))
        return observe_all(params.net, obs), state

    def step_batch(self, keys: jax.Array, state: EnvState, actions: jax.Array, params: EnvParams | None = None):
        """One decision for B environments in lockstep; ``actions`` (B, G). Returns batched
        (obs (B, D), state, reward (B,), done (B,), info); environment i matches ``step``."""
        params = params or self.default_params()
        net = params.net
        control = jax.vmap(self.control, in_axes=(None, 0), out_axes=-1)(net, actions)
        model_state, acc, obs = self._simulate(params, state, control)
        axes = self._obs_axes(obs)
        per_segment = jax.vmap(self.reward, in_axes=(None, axes))(net, obs)
        reward = per_segment.sum(axis=-1)
        done = jnp.broadcast_to(state.interval + 1 >= self.n_intervals, reward.shape)
        next_obs = jax.vmap(self.observation, in_axes=(None, axes))(net, obs)
        stepped, info = self._advance(state, model_state, acc, obs, per_segment, done, next_obs)
        if self.config.auto_reset:
            ended = stepped.interval >= self.n_intervals
            reset_obs, reset_state = self.reset_batch(keys, params)
            stepped = jax.tree.map(lambda r, s: jnp.where(ended, r, s), reset_state, stepped)
            next_obs = jnp.where(ended, reset_obs, next_obs)
        return next_obs, stepped, reward, done, info

    def sharded_step_batch(self):
        """``step_batch`` with the batch split over the local devices (``shard_map``; e.g. CPU
        cores exposed by ``rollout.use_cpu_cores``), the same numbers; ``step_batch`` itself on
        one device. A batch that does not divide by the device count is padded with copies of its
        first environment, which are dropped from the outputs."""
        n_dev = jax.local_device_count()
        if n_dev == 1:
            return self.step_batch
        spec = jax.sharding.PartitionSpec
        batch_last = lambda x: spec(*(None,) * (x.ndim - 1), BATCH_AXIS) if x.ndim else spec()  # noqa: E731

        def step(keys, state, actions, params=None):
            params = params or self.default_params()
            batch, pad = keys.shape[0], -keys.shape[0] % n_dev
            if pad:
                keys, actions = (jnp.concatenate([x, jnp.repeat(x[:1], pad, axis=0)]) for x in (keys, actions))
                state = jax.tree.map(lambda x: _pad_last(x, pad) if x.ndim else x, state)
            state_spec, first = jax.tree.map(batch_last, state), spec(BATCH_AXIS)
            in_specs, out_specs = (first, state_spec, first, spec()), (first, state_spec, first, first, first)
            sharded = split_over_devices(self.step_batch, n_dev, in_specs, out_specs)
            obs, state, reward, done, info = sharded(keys, state, actions, params)
            if pad:
                obs, reward, done, info = jax.tree.map(lambda x: x[:batch], (obs, reward, done, info))
                state = jax.tree.map(lambda x: x[..., :batch] if x.ndim else x, state)
            return obs, state, reward, done, info

        return step


def _pad_last(x, pad: int):
    """``x`` with ``pad`` copies of its first entry on the last (batch) axis."""
    return jnp.concatenate([x, jnp.repeat(x[..., :1], pad, axis=-1)], axis=-1)
