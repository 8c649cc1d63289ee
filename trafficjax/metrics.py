"""The study's network measures (Vissim names) and ours, computed macroscopically; see docs/metrics.md.

Accumulated inside the rollout scan, so memory stays flat however long the episode.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from trafficjax.batching import add_all, trailing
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
    """Running sums over an episode (scalars, or (*B) for a batch-last rollout); with vehicle
    classes, ``classes`` holds the same sums per class ((K, *B)), whose sums over K are these."""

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
    classes: Accumulators | None = None  # per class (K, *B); None for one class

    @classmethod
    def zeros(cls, batch: tuple[int, ...] = (), n_classes: int = 1) -> Accumulators:
        per_class = None if n_classes == 1 else cls(*(jnp.zeros((n_classes, *batch), jnp.float32) for _ in range(11)))
        return cls(*(jnp.zeros(batch, jnp.float32) for _ in range(11)), classes=per_class)


_SUMMED = ("vht", "vkt", "delay_vh", "stop_delay_vh", "stops", "co2_g")  # the measures' per-cell terms


def _cell_terms(net: Network, vehicles, v, desired, inflow_veh) -> dict[str, jax.Array]:
    """One step's per-cell terms (C, *B) of the measures; ``vehicles`` are the step's starting
    vehicles, ``v`` its space-mean speeds (one class, or one class of several)."""
    dt_h = net.sim.dt_s / 3600.0
    n_batch = jnp.ndim(vehicles) - 1
    vht_c = vehicles * dt_h
    vkt_c = vht_c * v
    stopped = v < net.sim.stop_speed_kmh
    up = net.topo.upstream_cell
    has_up = trailing(up >= 0, n_batch)
    up_index = np.maximum(up, 0).astype(np.uint32)  # unsigned: a constant gather, no fix-up
    upstream_moving = jnp.where(has_up, v[up_index] >= net.sim.stop_speed_kmh, False)  # gather on the cell axis
    return {
        "vht": vht_c,
        "vkt": vkt_c,
        # Vissim's delay: time lost against the desired speed in force (the compliance-blended
        # limit, at most v_f), so a commanded slow-down is no delay (the study's Table 1, note 1).
        "delay_vh": vht_c * jnp.maximum(1.0 - v / desired, 0.0),
        "stop_delay_vh": jnp.where(stopped, vht_c, 0.0),
        "stops": jnp.where(stopped & upstream_moving, inflow_veh, 0.0),
        "co2_g": vkt_c * co2_g_per_km(v),
    }


@struct.dataclass
class ClassSums:
    """Per class, an interval's sums of the measures' terms in each cell (C, *B) and at each
    origin (O, *B) or destination (D, *B), one array per class (a K-tuple: stacked (K, C, *B) sums
    would make every step's add a concatenation, which XLA's CPU loops do not vectorise): adding a
    step is elementwise, and ``fold`` reduces them over cells and origins once per interval. The
    delay against the free speed is derived there, Σ vht·(1 − v/v_f) = Σ vht − Σ vkt / v_f per
    cell, as for one class."""

    vht: tuple[jax.Array, ...]  # K × (C, *B)
    vkt: tuple[jax.Array, ...]  # K × (C, *B)
    delay_vh: tuple[jax.Array, ...]  # K × (C, *B)
    stop_delay_vh: tuple[jax.Array, ...]  # K × (C, *B)
    stops: tuple[jax.Array, ...]  # K × (C, *B)
    co2_g: tuple[jax.Array, ...]  # K × (C, *B)
    latent_vh: tuple[jax.Array, ...]  # K × (O, *B)
    demanded_veh: tuple[jax.Array, ...]  # K × (O, *B)
    entered_veh: tuple[jax.Array, ...]  # K × (O, *B)
    arrived_veh: tuple[jax.Array, ...]  # K × (D, *B)


@struct.dataclass
class CellSums:
    """Per-cell (C, *B) and per-origin/destination sums over one control interval of the
    measures' terms and of what the observation reports: adding them each step is elementwise,
    ``fold`` reduces the measures' terms over cells once per interval, and ``observe`` turns the
    interval's sums into the controller's view. The delay against the free speed is not summed: it
    is Σ vht·(1 − v/v_f) = Σ vht − Σ vkt / v_f per cell, as v_f is fixed. With vehicle classes,
    ``classes`` holds the measures' sums per class and cell (``ClassSums``), from which ``fold``
    takes the totals too; the per-cell totals are then only vht, vkt (the observation's speed) and
    the flows."""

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
    classes: ClassSums | None = None  # per class (K, ·, *B); None for one class

    @classmethod
    def zeros(cls, net: Network, batch: tuple[int, ...] = ()) -> CellSums:
        c, o, d = net.topo.n_cells, net.topo.n_origins, len(net.topo.destination_cell)
        k = net.topo.n_classes
        per_class = None
        if k > 1:
            shapes = (c, c, c, c, c, c, o, o, o, d)
            per_class = ClassSums(*(tuple(jnp.zeros((n, *batch), jnp.float32) for _ in range(k)) for n in shapes))
        return cls(*(jnp.zeros((n, *batch), jnp.float32) for n in (c, c, c, c, c, c, c, c, o, o, o, d)), per_class)

    def add(self, net: Network, state, flows: StepFlows, arrivals_veh, arrival_share=None) -> CellSums:
        """Add one step; ``state`` is the model state at the start of the step (``vehicles`` (C, *B),
        ``queue_veh`` (O, *B), and ``class_vehicles`` / ``class_queue_veh`` with classes);
        ``arrival_share`` (O, K, *B) splits ``arrivals_veh`` by class."""
        dt_h = net.sim.dt_s / 3600.0
        classes = None
        if flows.class_outflow_veh is None:
            terms = _cell_terms(net, state.vehicles, flows.speed_kmh, flows.desired_speed_kmh, flows.inflow_veh)
            summed = {name: getattr(self, name) + terms[name] for name in _SUMMED}
        else:
            # Each class's terms from its own (C, *B) slices, added to its per-cell sums: elementwise
            # work only (reductions over cells, and over classes but for vht and vkt, wait for ``fold``).
            per_class = [
                _cell_terms(
                    net,
                    state.class_vehicles[u],
                    flows.class_speed_kmh[u],
                    flows.class_desired_speed_kmh[u],
                    flows.class_inflow_veh[u],
                )
                for u in range(flows.class_outflow_veh.shape[0])
            ]
            summed = {name: getattr(self, name) for name in _SUMMED}  # totals per cell: only vht, vkt (observe)
            summed["vht"] = self.vht + add_all([terms["vht"] for terms in per_class])
            summed["vkt"] = self.vkt + add_all([terms["vkt"] for terms in per_class])
            c = self.classes
            arrived_u = arrivals_veh[None] * jnp.moveaxis(arrival_share, 1, 0)  # (K, O, *B)
            origins = {
                "latent_vh": state.class_queue_veh * dt_h,
                "demanded_veh": arrived_u,
                "entered_veh": flows.class_entered_veh,
                "arrived_veh": flows.class_exited_veh,
            }
            classes = ClassSums(
                **{
                    name: tuple(s_u + t[name] for s_u, t in zip(getattr(c, name), per_class, strict=True))
                    for name in _SUMMED
                },
                **{name: tuple(s_u + x[u] for u, s_u in enumerate(getattr(c, name))) for name, x in origins.items()},
            )
        return CellSums(
            **summed,
            inflow_veh=self.inflow_veh + flows.inflow_veh,
            outflow_veh=self.outflow_veh + flows.outflow_veh,
            latent_vh=self.latent_vh + state.queue_veh * dt_h,
            demanded_veh=self.demanded_veh + arrivals_veh,
            entered_veh=self.entered_veh + flows.entered_veh,
            arrived_veh=self.arrived_veh + flows.exited_veh,
            classes=classes,
        )


_FIELDS = [f.name for f in dataclasses.fields(Accumulators) if f.name != "classes"]


def _interval(net: Network, sums) -> dict[str, jax.Array]:
    """An interval's sums (``CellSums``, or one class's sums of ``ClassSums``) reduced over cells
    (and origins, destinations), the delay against the free speed derived per cell."""
    terms = {name: getattr(sums, name) for name in _FIELDS if name != "free_delay_vh"}
    free = trailing(net.free_speed_kmh, jnp.ndim(sums.vht) - 1)
    terms["free_delay_vh"] = sums.vht - sums.vkt / free  # Σ vht·(1 − v/v_f)
    return {name: terms[name].sum(axis=0) for name in _FIELDS}


def fold(net: Network, acc: Accumulators, sums: CellSums) -> Accumulators:
    """Add an interval's per-cell sums to the episode's running sums (reducing the cell axis);
    with vehicle classes, the per-class sums, and the totals as their sums over the classes."""
    if sums.classes is None:
        interval = _interval(net, sums)
        return Accumulators(**{name: getattr(acc, name) + interval[name] for name in _FIELDS})
    k = len(sums.classes.vht)
    each = [_interval(net, jax.tree.map(lambda x, u=u: x[u], sums.classes, is_leaf=_is_tuple)) for u in range(k)]
    classes = Accumulators(
        **{name: getattr(acc.classes, name) + jnp.stack([e[name] for e in each]) for name in _FIELDS}
    )
    totals = {name: getattr(acc, name) + add_all([e[name] for e in each]) for name in _FIELDS}
    return Accumulators(**totals, classes=classes)


def _is_tuple(x) -> bool:
    return isinstance(x, tuple)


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


def finalize_classes(net: Network, acc: Accumulators, state) -> dict[str, dict[str, jax.Array]] | None:
    """The measures of each vehicle class (class id -> ``finalize``'s dict), from the per-class sums
    and the final state's ``class_vehicles`` (K, C, *B) / ``class_queue_veh`` (K, O, *B); None for
    one class. Delays are against each class's own desired speed in force."""
    if acc.classes is None:
        return None
    per = finalize(acc.classes, jnp.moveaxis(state.class_vehicles, 0, 1), jnp.moveaxis(state.class_queue_veh, 0, 1))
    return {cid: {name: v[k] for name, v in per.items()} for k, cid in enumerate(net.topo.class_ids)}
