"""Compile a scenario for METANET: the shared cell network with segments as cells, plus parameters.

Links are cut into segments with ``compile_network(cell_length_m=segment length,
time_step_s=T)``, so topology, origins, signals and super-segments are those every other part
of trafficjax uses; METANET's own parameters go in ``Network.model_params``.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from trafficjax.errors import ScenarioError
from trafficjax.network import Network
from trafficjax.scenario.compile import compile_network
from trafficjax.scenario.metanet_spec import MetanetSpec
from trafficjax.scenario.spec import ScenarioSpec


@dataclasses.dataclass(frozen=True, eq=False)
class MetanetLayout:
    """Static index arrays of the METANET step (C cells = segments, O origins).

    Every segment lists the segments it receives from (its upstream neighbour, or the incoming
    links' last segments at a node, K slots) and the segments it anticipates (its downstream
    neighbour, or the outgoing links' first segments, M slots), so the step reads neighbours
    with one gather each and never builds per-node arrays.
    """

    up_cells: np.ndarray  # (C, K) segments feeding c (0 where masked)
    up_mask: np.ndarray  # (C, K) bool
    prev_in_link: np.ndarray  # (C,) bool: up_cells[c, 0] is c − 1 of the same link
    feed_node: np.ndarray  # (C,) node feeding a link's first segment (0 where none)
    feed_slot: np.ndarray  # (C,) that node's output slot (turning rate index)
    feed_mask: np.ndarray  # (C,) bool
    down_cells: np.ndarray  # (C, M) segments c anticipates (0 where masked)
    down_mask: np.ndarray  # (C, M) bool
    minor_cell: np.ndarray  # (C,) last segment of the merging on-ramp link of the node feeding c
    minor_mask: np.ndarray  # (C,) bool
    ramp_origins: np.ndarray  # (C, P) on-ramp origins joining at the node feeding c
    ramp_mask: np.ndarray  # (C, P) bool
    cell_origin: np.ndarray  # (C,) mainstream origin feeding the segment (0 where none)
    origin_mask: np.ndarray  # (C,) bool
    cell_destination: np.ndarray  # (C,) destination drained by the segment (0 where none)
    destination_mask: np.ndarray  # (C,) bool
    cell_signal: np.ndarray  # (C,) signal metering the segment's outflow (0 where none)
    signal_mask: np.ndarray  # (C,) bool
    bypass: np.ndarray  # (C,) bool: segments of on-ramp links, replaced by their origin's queue
    onramp: np.ndarray  # (O,) bool: origin is a metered on-ramp at its link's end node
    onramp_signal: np.ndarray  # (O,) signal giving its metering rate r (0 where none)
    onramp_signal_mask: np.ndarray  # (O,) bool
    onramp_first_cell: np.ndarray  # (O,) segment after the on-ramp (ρ_1); the origin cell otherwise


@struct.dataclass
class MetanetParams:
    """METANET parameters (scalars ()) and per-segment arrays (C,); see docs/metanet.md."""

    tau_h: jax.Array  # () relaxation time τ
    kappa_vpkmpl: jax.Array  # () κ
    eta_km2ph: jax.Array  # () η
    a: jax.Array  # () exponent of V(ρ)
    delta: jax.Array  # () on-ramp merging δ
    phi: jax.Array  # () lane-drop φ
    alpha: jax.Array  # () non-compliance α
    critical_vpkmpl: jax.Array  # (C,) ρ_crit
    max_vpkmpl: jax.Array  # (C,) ρ_max
    dropped_lanes: jax.Array  # (C,) Δλ at a link's last segment before a lane drop, else 0
    initial_vpkmpl: jax.Array  # (C,) initial density
    initial_speed_kmh: jax.Array  # (C,) initial speed
    destination_time_s: jax.Array  # (D, K) knots of the downstream density profile
    destination_vpkmpl: jax.Array  # (D, K) 0 = free outflow
    layout: MetanetLayout = struct.field(pytree_node=False)


def _fail(source: str, field: str, message: str):
    raise ScenarioError(message, source=source, field=field)


def _check_time(spec: ScenarioSpec, m: MetanetSpec, source: str, seg_m: float, step_s: float):
    """Refuse T > L / v_free (naming the largest valid T), T > τ and steps that split intervals."""
    field = "metanet.time_step_s" if m.time_step_s is not None else "simulation.time_step_s"
    limits = [(min(seg_m, lk.length_m) / (lk.free_speed_kmh / 3.6), lk) for lk in spec.links]
    largest, link = min(limits, key=lambda x: x[0])
    if step_s > largest + 1e-9:
        _fail(
            source,
            field,
            f"METANET step {step_s:g} s exceeds L / v_free on link {link.id!r} ({min(seg_m, link.length_m):g} m "
            f"at {link.free_speed_kmh:g} km/h); the largest valid step is {math.floor(largest * 1000) / 1000} s "
            f"(or lengthen metanet.segment_length_m)",
        )
    if step_s > m.tau_s:
        _fail(source, field, f"METANET step {step_s:g} s exceeds tau_s={m.tau_s:g} s; use a step ≤ {m.tau_s:g} s")
    sim = spec.simulation
    for name, value in (("control_interval_s", sim.control_interval_s), ("horizon_s", sim.horizon_s)):
        ratio = value / step_s
        if abs(ratio - round(ratio)) > 1e-6:
            _fail(source, field, f"simulation.{name}={value:g} s is not a whole number of METANET steps ({step_s:g} s)")


def _per_link(values: dict, net: Network, source: str, field: str, default: np.ndarray) -> np.ndarray:
    """Per-segment array from ``{link: value or [one per segment]}``; other links keep ``default``."""
    topo, out = net.topo, default.copy()
    for lid, value in values.items():
        if lid not in topo.link_ids:
            _fail(source, f"{field}.{lid}", f"unknown link; known: {sorted(topo.link_ids)}")
        cells = topo.link_cells(lid)
        if isinstance(value, list):
            if len(value) != len(cells):
                _fail(source, f"{field}.{lid}", f"give {len(cells)} values, one per segment (got {len(value)})")
            out[cells] = value
        else:
            out[cells] = value
    return out


def _padded(rows: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Ragged lists of indices as a (len, width) array padded with 0 and its mask."""
    width = max([len(r) for r in rows] + [1])
    index = np.zeros((len(rows), width), np.int32)
    mask = np.zeros((len(rows), width), bool)
    for i, r in enumerate(rows):
        index[i, : len(r)], mask[i, : len(r)] = r, True
    return index, mask


def _node_slots(topo):
    """first segment -> (node, output slot) and last segment -> node, for every node link."""
    node_of_out, node_of_in = {}, {}
    for n, slot in zip(*np.nonzero(topo.node_out_mask), strict=True):
        node_of_out[int(topo.node_out[n, slot])] = (int(n), int(slot))
    for n, k in zip(*np.nonzero(topo.node_in_mask), strict=True):
        node_of_in[int(topo.node_in[n, k])] = int(n)
    return node_of_out, node_of_in


def _onramps(spec: ScenarioSpec, m: MetanetSpec, topo, node_of_in, source: str):
    """(O,) on-ramp flags, (C,) bypassed segments (the ramps' own links) and node -> ramp origins."""
    origin_ids, link_of = list(topo.origin_ids), {o.id: o.link for o in spec.origins}
    onramp = np.zeros(len(origin_ids), bool)
    for i, oid in enumerate(m.onramps):
        if oid not in origin_ids:
            _fail(source, f"metanet.onramps[{i}]", f"unknown origin {oid!r}; known: {origin_ids}")
        if int(topo.link_cells(link_of[oid])[-1]) not in node_of_in:
            _fail(source, f"metanet.onramps[{i}]", f"origin {oid!r}'s link ends at a destination, not a merge node")
        onramp[origin_ids.index(oid)] = True
    bypass = np.zeros(topo.n_cells, bool)
    ramps_at = {}  # node -> on-ramp origins joining there
    for o in np.flatnonzero(onramp):
        cells = topo.link_cells(link_of[origin_ids[o]])
        bypass[cells] = True
        ramps_at.setdefault(node_of_in[int(cells[-1])], []).append(int(o))
    return onramp, bypass, ramps_at


def _neighbours(topo, node_of_out, node_of_in, bypass, ramps_at) -> dict:
    """Per segment: upstream segments, downstream segments, joining on-ramps, the feeding node and
    the minor input (the layout's neighbour fields)."""
    n_cells = topo.n_cells
    prev_in_link = np.r_[False, topo.interior[:-1]]
    feed_node, feed_slot = np.zeros(n_cells, np.int32), np.zeros(n_cells, np.int32)
    feed_mask = np.zeros(n_cells, bool)
    minor_cell, minor_mask = np.zeros(n_cells, np.int32), np.zeros(n_cells, bool)
    up, down, ramps = [], [], []
    for c in range(n_cells):
        if prev_in_link[c]:
            up.append([c - 1])
            ramps.append([])
        elif c in node_of_out:
            n, slot = node_of_out[c]
            feed_node[c], feed_slot[c], feed_mask[c] = n, slot, True
            inputs = zip(topo.node_in[n], topo.node_in_mask[n], strict=True)
            up.append([int(x) for x, ok in inputs if ok and not bypass[x]])  # bypassed links carry no flow
            ramps.append(ramps_at.get(n, []))
            if topo.node_minor[n] >= 0 and not bypass[topo.node_in[n, topo.node_minor[n]]]:
                minor_cell[c], minor_mask[c] = topo.node_in[n, topo.node_minor[n]], True
        else:  # fed by an origin
            up.append([])
            ramps.append([])
        if topo.interior[c]:
            down.append([c + 1])
        elif c in node_of_in:
            n = node_of_in[c]
            down.append([int(x) for x, ok in zip(topo.node_out[n], topo.node_out_mask[n], strict=True) if ok])
        else:  # drains into a destination
            down.append([])
    (up_cells, up_mask), (down_cells, down_mask), (ramp_origins, ramp_mask) = map(_padded, (up, down, ramps))
    return dict(
        up_cells=up_cells,
        up_mask=up_mask,
        prev_in_link=prev_in_link,
        feed_node=feed_node,
        feed_slot=feed_slot,
        feed_mask=feed_mask,
        down_cells=down_cells,
        down_mask=down_mask,
        minor_cell=minor_cell,
        minor_mask=minor_mask,
        ramp_origins=ramp_origins,
        ramp_mask=ramp_mask,
    )


def _per_cell(n_cells: int, cells):
    """(C,) index and mask arrays from (index, cell) pairs."""
    index, mask = np.zeros(n_cells, np.int32), np.zeros(n_cells, bool)
    for i, c in cells:
        index[c], mask[c] = i, True
    return index, mask


def _layout(spec: ScenarioSpec, m: MetanetSpec, net: Network, source: str) -> MetanetLayout:
    topo = net.topo
    n_cells = topo.n_cells
    node_of_out, node_of_in = _node_slots(topo)
    onramp, bypass, ramps_at = _onramps(spec, m, topo, node_of_in, source)
    cell_origin, origin_mask = _per_cell(n_cells, ((o, c) for o, c in enumerate(topo.origin_cell) if not onramp[o]))
    cell_destination, destination_mask = _per_cell(n_cells, enumerate(topo.destination_cell))
    signals = ((r, c) for r, c in enumerate(topo.signal_cell) if not bypass[c])
    cell_signal, signal_mask = _per_cell(n_cells, signals)

    origin_ids, link_of = list(topo.origin_ids), {o.id: o.link for o in spec.origins}
    onramp_signal = np.zeros(len(origin_ids), np.int32)
    onramp_signal_mask = np.zeros(len(origin_ids), bool)
    onramp_first_cell = np.array(topo.origin_cell, np.int32)
    for o in np.flatnonzero(onramp):
        lid = link_of[origin_ids[o]]
        onramp_first_cell[o] = topo.node_out[node_of_in[int(topo.link_cells(lid)[-1])], 0]
        if lid in topo.signal_links:
            onramp_signal[o], onramp_signal_mask[o] = topo.signal_links.index(lid), True
    return MetanetLayout(
        **_neighbours(topo, node_of_out, node_of_in, bypass, ramps_at),
        cell_origin=cell_origin,
        origin_mask=origin_mask,
        cell_destination=cell_destination,
        destination_mask=destination_mask,
        cell_signal=cell_signal,
        signal_mask=signal_mask,
        bypass=bypass,
        onramp=onramp,
        onramp_signal=onramp_signal,
        onramp_signal_mask=onramp_signal_mask,
        onramp_first_cell=onramp_first_cell,
    )


def _dropped_lanes(net: Network, layout: MetanetLayout) -> np.ndarray:
    """Δλ = λ − Σ λ_out (≥ 0) at each link's last segment: lanes lost at the node it feeds."""
    lanes = np.asarray(net.lanes)
    lanes_out = np.where(layout.down_mask, lanes[layout.down_cells], 0.0).sum(-1)
    at_node = ~net.topo.interior & layout.down_mask.any(-1)
    return np.where(at_node, np.maximum(lanes - lanes_out, 0.0), 0.0)


def _destination_profile(spec: ScenarioSpec, m: MetanetSpec, source: str) -> tuple[np.ndarray, np.ndarray]:
    links = [d.link for d in spec.destinations]
    for lid in m.destination_density_vpkmpl:
        if lid not in links:
            _fail(source, f"metanet.destination_density_vpkmpl.{lid}", f"not a destination link; those are {links}")
    rows = [m.destination_density_vpkmpl.get(lid, [(0.0, 0.0)]) for lid in links]
    width = max(len(r) for r in rows)
    padded = [r + [r[-1]] * (width - len(r)) for r in rows]
    return np.array([[t for t, _ in r] for r in padded]), np.array([[v for _, v in r] for r in padded])


def default_segment_length(spec: ScenarioSpec, m: MetanetSpec, step_s: float) -> float:
    """The scenario's cell length, raised if needed to (v_free + √(η/τ))·T (whole 10 m).

    √(ρ·η/(τ·(ρ + κ))) < √(η/τ) bounds how much faster than the traffic METANET's fastest
    characteristic runs; segments shorter than the distance it covers in one step let
    checkerboard oscillations grow (seen at T = 5 s on 150 m segments), so the default avoids them.
    """
    fastest = max(lk.free_speed_kmh for lk in spec.links) + math.sqrt(m.eta_km2ph / (m.tau_s / 3600.0))
    return max(spec.simulation.cell_length_m, 10.0 * math.ceil(fastest / 3.6 * step_s / 10.0))


def build_network(scenario) -> Network:
    """The METANET network of a loaded ``Scenario``: segments as cells, parameters in ``model_params``."""
    spec, source = scenario.spec, scenario.source
    m = spec.metanet or MetanetSpec()
    step_s = m.time_step_s or spec.simulation.time_step_s
    seg_m = m.segment_length_m or default_segment_length(spec, m, step_s)
    _check_time(spec, m, source, seg_m, step_s)
    net = compile_network(spec, source, cell_length_m=seg_m, time_step_s=step_s)
    layout = _layout(spec, m, net, source)

    free = np.asarray(net.free_speed_kmh, np.float64)
    if m.critical_density_vpkmpl is not None:
        critical = np.full(net.topo.n_cells, m.critical_density_vpkmpl)
    else:  # so that METANET's capacity λ·ρ_crit·V(ρ_crit) equals the link's capacity
        critical = np.asarray(net.capacity_vphpl, np.float64) * math.exp(1.0 / m.a) / free
    top = np.asarray(net.jam_density_vpkmpl, np.float64)
    if m.max_density_vpkmpl is not None:
        top = np.full(net.topo.n_cells, m.max_density_vpkmpl)
    if np.any(top <= critical):
        c = int(np.argmax(top <= critical))
        lid = net.topo.link_ids[net.topo.cell_link[c]]
        field = "metanet.max_density_vpkmpl" if m.max_density_vpkmpl is not None else "metanet.critical_density_vpkmpl"
        _fail(source, field, f"ρ_max={top[c]:.1f} must exceed ρ_crit={critical[c]:.1f} veh/km/lane on link {lid!r}")

    rho0 = _per_link(m.initial_density_vpkmpl, net, source, "metanet.initial_density_vpkmpl", np.zeros(len(free)))
    rho0[layout.bypass] = 0.0
    equilibrium = free * np.exp(-((rho0 / critical) ** m.a) / m.a)
    v0 = _per_link(m.initial_speed_kmh, net, source, "metanet.initial_speed_kmh", equilibrium)
    dest_t, dest_rho = _destination_profile(spec, m, source)
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    params = MetanetParams(
        tau_h=f32(m.tau_s / 3600.0),
        kappa_vpkmpl=f32(m.kappa_vpkmpl),
        eta_km2ph=f32(m.eta_km2ph),
        a=f32(m.a),
        delta=f32(m.delta),
        phi=f32(m.phi),
        alpha=f32(m.alpha),
        critical_vpkmpl=f32(critical),
        max_vpkmpl=f32(top),
        dropped_lanes=f32(_dropped_lanes(net, layout)),
        initial_vpkmpl=f32(rho0),
        initial_speed_kmh=f32(v0),
        destination_time_s=f32(dest_t),
        destination_vpkmpl=f32(dest_rho),
        layout=layout,
    )
    return net.replace(model_params=params)
