"""The study's network measures (Vissim names) and ours, computed macroscopically; see docs/metrics.md.

Accumulated inside the rollout scan, so memory stays flat however long the episode.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from trafficjax.batching import columns
from trafficjax.model import StepFlows
from trafficjax.network import Network

# Barth & Boriboonsomsin (2008), "Real-world CO2 impacts of traffic congestion", TRR 2058:
# ln(CO2 g/mile) = Σ b_k·v^k with v in mph, for light-duty vehicles at steady average speed.
CO2_COEFFS = (7.362867270508520, -0.149814315838651, 0.004214810510200, -4.9253951464e-5, 2.17166574e-7)
KM_PER_MILE = 1.609344

# name -> (unit, desired direction, group) for tables
MEASURES = {
    "VEHARR": ("veh", "up", "throughput"),
    "DISTTOT": ("veh·km", "up", "throughput"),
    "SPEEDAVG": ("km/h", "up", "flow smoothness"),
    "STOPSAVG": ("stops/veh", "down", "flow smoothness"),
    "STOPSTOT": ("stops", "down", "flow smoothness"),
    "DELAYAVG": ("s/veh", "down", "delay"),
    "DELAYAVG_FREESPEED": ("s/veh", "down", "delay"),
    "DELAYSTOPAVG": ("s/veh", "down", "delay"),
    "DELAYTOT": ("veh·h", "down", "delay"),
    "DELAYTOT_FREESPEED": ("veh·h", "down", "delay"),
    "DELAYSTOPTOT": ("veh·h", "down", "delay"),
    "DELAYLATENT": ("veh·h", "down", "congestion"),
    "DEMANDLATENT": ("veh", "down", "congestion"),
    "VEHACT": ("veh", "down", "congestion"),
    "TRAVTMAVG": ("s/veh", "down", "delay"),
    "EMISSIONSCO2": ("g/veh·m", "down", "emissions"),
    "CO2TOT": ("kg", "down", "emissions"),
    "TTS": ("veh·h", "down", "delay"),
}


def co2_g_per_km(speed_kmh: jax.Array) -> jax.Array:
    """Speed-dependent CO₂ factor (g/veh-km), Barth & Boriboonsomsin (2008); speed clipped to
    the fitted range 2.5–80 mph."""
    mph = jnp.clip(speed_kmh / KM_PER_MILE, 2.5, 80.0)
    log_g_per_mile = sum(b * mph**k for k, b in enumerate(CO2_COEFFS))
    return jnp.exp(log_g_per_mile) / KM_PER_MILE


@struct.dataclass
class Accumulators:
    """Running sums over an episode (scalars, or (*B) for a batch-last rollout)."""

    vht: jax.Array  # veh·h in the network
    vkt: jax.Array  # veh·km
    delay_vh: jax.Array  # veh·h lost against the desired speed in force (Vissim's delay)
    free_delay_vh: jax.Array  # veh·h lost against the free speed
    stop_delay_vh: jax.Array  # veh·h spent in stopped cells
    stops: jax.Array  # veh entering a stopped cell from a moving one
    co2_g: jax.Array
    latent_vh: jax.Array  # veh·h waiting in origin queues
    demanded_veh: jax.Array
    entered_veh: jax.Array
    arrived_veh: jax.Array

    @classmethod
    def zeros(cls, batch: tuple[int, ...] = ()) -> Accumulators:
        return cls(*(jnp.zeros(batch, jnp.float32) for _ in range(11)))


@struct.dataclass
class CellSums:
    """Per-cell (C, *B) and per-origin/destination sums over one control interval of the
    measures' terms and of what the observation reports: adding them each step is elementwise,
    ``fold`` reduces the measures' terms over cells once per interval, and ``observe`` turns the
    interval's sums into the controller's view. The delay against the free speed is not summed: it
    is Σ vht·(1 − v/v_f) = Σ vht − Σ vkt / v_f per cell, as v_f is fixed."""

    vht: jax.Array  # (C, *B)
    vkt: jax.Array  # (C, *B)
    delay_vh: jax.Array  # (C, *B)
    stop_delay_vh: jax.Array  # (C, *B)
    stops: jax.Array  # (C, *B)
    co2_g: jax.Array  # (C, *B)
    inflow_veh: jax.Array  # (C, *B)
    outflow_veh: jax.Array  # (C, *B)
    latent_vh: jax.Array  # (O, *B)
    demanded_veh: jax.Array  # (O, *B)
    entered_veh: jax.Array  # (O, *B)
    arrived_veh: jax.Array  # (D, *B)

    @classmethod
    def zeros(cls, net: Network, batch: tuple[int, ...] = ()) -> CellSums:
        c, o, d = net.topo.n_cells, net.topo.n_origins, len(net.topo.destination_cell)
        return cls(*(jnp.zeros((n, *batch), jnp.float32) for n in (c, c, c, c, c, c, c, c, o, o, o, d)))

    def add(self, net: Network, vehicles, queue_veh, flows: StepFlows, arrivals_veh) -> CellSums:
        """Add one step; ``vehicles`` and ``queue_veh`` are the state at the start of the step."""
        dt_h = net.sim.dt_s / 3600.0
        col = columns(vehicles)
        v = flows.speed_kmh
        vht_c = vehicles * dt_h
        vkt_c = vht_c * v
        stopped = v < net.sim.stop_speed_kmh
        up = net.topo.upstream_cell
        has_up = col(up >= 0)
        up_index = np.maximum(up, 0).astype(np.uint32)  # unsigned: a constant gather, no fix-up
        upstream_moving = jnp.where(has_up, v[up_index] >= net.sim.stop_speed_kmh, False)
        return CellSums(
            vht=self.vht + vht_c,
            vkt=self.vkt + vkt_c,
            # Vissim's delay: time lost against the desired speed in force (the compliance-blended
            # limit, at most v_f), so a commanded slow-down is no delay (the study's Table 1, note 1).
            delay_vh=self.delay_vh + vht_c * jnp.maximum(1.0 - v / flows.desired_speed_kmh, 0.0),
            stop_delay_vh=self.stop_delay_vh + jnp.where(stopped, vht_c, 0.0),
            stops=self.stops + jnp.where(stopped & upstream_moving, flows.inflow_veh, 0.0),
            co2_g=self.co2_g + vkt_c * co2_g_per_km(v),
            inflow_veh=self.inflow_veh + flows.inflow_veh,
            outflow_veh=self.outflow_veh + flows.outflow_veh,
            latent_vh=self.latent_vh + queue_veh * dt_h,
            demanded_veh=self.demanded_veh + arrivals_veh,
            entered_veh=self.entered_veh + flows.entered_veh,
            arrived_veh=self.arrived_veh + flows.exited_veh,
        )


def fold(net: Network, acc: Accumulators, sums: CellSums) -> Accumulators:
    """Add an interval's per-cell sums to the episode's running sums (reducing the first axis)."""
    terms = {f.name: getattr(sums, f.name) for f in dataclasses.fields(CellSums)}
    terms["free_delay_vh"] = sums.vht - sums.vkt / columns(sums.vht)(net.free_speed_kmh)  # Σ vht·(1 − v/v_f)
    return Accumulators(
        **{f.name: getattr(acc, f.name) + terms[f.name].sum(axis=0) for f in dataclasses.fields(Accumulators)}
    )


def finalize(acc: Accumulators, vehicles, queue_veh) -> dict[str, jax.Array]:
    """The measures (see ``MEASURES`` for units) from the sums and the final state (cells first)."""
    active = vehicles.sum(axis=0)
    latent = queue_veh.sum(axis=0)
    served = jnp.maximum(acc.arrived_veh + active, 1e-9)
    per_vehicle_s = 3600.0 / served
    return {
        "VEHARR": acc.arrived_veh,
        "DISTTOT": acc.vkt,
        "SPEEDAVG": acc.vkt / jnp.maximum(acc.vht, 1e-9),
        "STOPSAVG": acc.stops / served,
        "STOPSTOT": acc.stops,
        "DELAYAVG": acc.delay_vh * per_vehicle_s,
        "DELAYAVG_FREESPEED": acc.free_delay_vh * per_vehicle_s,
        "DELAYSTOPAVG": acc.stop_delay_vh * per_vehicle_s,
        "DELAYTOT": acc.delay_vh,
        "DELAYTOT_FREESPEED": acc.free_delay_vh,
        "DELAYSTOPTOT": acc.stop_delay_vh,
        "DELAYLATENT": acc.latent_vh,
        "DEMANDLATENT": latent,
        "VEHACT": active,
        "TRAVTMAVG": acc.vht * per_vehicle_s,
        # Normalised for latent demand: scaled up to all vehicles that wanted to travel, so a
        # controller cannot look cleaner by keeping vehicles out of the network. EMISSIONSCO2 is
        # per vehicle-metre driven, as the study reports it; CO2TOT the mass.
        "EMISSIONSCO2": acc.co2_g / jnp.maximum(acc.vkt * 1000.0, 1e-9) * (served + latent) / served,
        "CO2TOT": acc.co2_g / 1000.0 * (served + latent) / served,
        "TTS": acc.vht + acc.latent_vh,
    }
