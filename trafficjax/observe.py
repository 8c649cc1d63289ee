"""What controllers see: per-cell interval averages and per-super-segment features.

The super-segment features are those of the study: density (veh/km/lane), mean speed (km/h),
mean gap (m), inflow and outflow (veh/h), averaged over the super-segment's cells.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from trafficjax.batching import columns
from trafficjax.metrics import CellSums
from trafficjax.network import Network

MAX_GAP_M = 1000.0  # gap reported for an empty road


@struct.dataclass
class Observation:
    """The network as seen at the end of a control interval (interval means where noted)."""

    time_s: jax.Array  # () end of the interval
    density_vpkmpl: jax.Array  # (C,) at the end of the interval
    speed_kmh: jax.Array  # (C,) space-mean speed over the interval (VKT / VHT)
    inflow_vph: jax.Array  # (C,) mean over the interval
    outflow_vph: jax.Array  # (C,) mean over the interval
    queue_veh: jax.Array  # (O,) origin queues at the end of the interval
    demand_vph: jax.Array  # (O,) mean arrival rate over the interval


def observe(net: Network, vehicles, queue_veh, sums: CellSums, time_s, interval_s) -> Observation:
    """Turn an interval's sums into an ``Observation`` (per-cell arrays may be (C, *B))."""
    per_hour = 3600.0 / interval_s
    col = columns(vehicles)
    free = col(jnp.minimum(net.free_speed_kmh, net.posted_limit_kmh))
    speed = jnp.where(sums.vht > 1e-9, sums.vkt / jnp.where(sums.vht > 1e-9, sums.vht, 1.0), free)
    return Observation(
        time_s=jnp.asarray(time_s, jnp.float32),
        density_vpkmpl=vehicles / col(net.length_km * net.lanes),
        speed_kmh=speed,
        inflow_vph=sums.inflow_veh * per_hour,
        outflow_vph=sums.outflow_veh * per_hour,
        queue_veh=queue_veh,
        demand_vph=sums.demanded_veh * per_hour,
    )


def initial_observation(net: Network, vehicles, queue_veh) -> Observation:
    """The observation before the first interval: the initial state, no flows yet."""
    sums = CellSums.zeros(net, jnp.shape(vehicles)[1:])
    return observe(net, vehicles, queue_veh, sums, 0.0, net.sim.control_interval_s)


def _group_mean(net: Network, values, weights):
    g = net.topo.n_groups
    total = jax.ops.segment_sum(values * weights, net.topo.cell_group, num_segments=g + 1)[:g]
    norm = jax.ops.segment_sum(weights, net.topo.cell_group, num_segments=g + 1)[:g]
    return total / jnp.maximum(norm, 1e-9)


def segment_features(net: Network, obs: Observation) -> jax.Array:
    """Per-super-segment features (G, 5): density, speed, gap, inflow, outflow (study units).

    Density is vehicles over lane-km; speed is the vehicle-weighted space-mean speed (the
    lane-km-weighted free speed when empty); gap = 1000/ρ − vehicle length, capped at 1 km.
    """
    lane_km = net.length_km * net.lanes
    rho = _group_mean(net, obs.density_vpkmpl, lane_km)
    veh = obs.density_vpkmpl * lane_km
    speed_loaded = _group_mean(net, obs.speed_kmh, veh + 1e-6 * lane_km)
    gap = jnp.clip(1000.0 / jnp.maximum(rho, 1e-3) - net.sim.vehicle_length_m, 0.0, MAX_GAP_M)
    ones = jnp.ones_like(lane_km)
    inflow = _group_mean(net, obs.inflow_vph, ones)
    outflow = _group_mean(net, obs.outflow_vph, ones)
    return jnp.stack([rho, speed_loaded, gap, inflow, outflow], axis=-1)
