"""METANET step (Messmer & Papageorgiou 1990; Kotsialos et al. 2002; Hegyi et al. 2005).

The state holds vehicles per segment (so every flow leaves one place and enters another and
vehicles are conserved exactly), the segment speeds and the origin queues. Each segment reads
its neighbours (inside a link, or across a node) through the static index arrays of
``MetanetLayout``, one gather each; nothing scatters.

``step`` also takes states and inputs with trailing batch axes (``vehicles`` (C, *B),
``Model.batch_last``): the batched rollout keeps episodes last, where per-segment work
vectorises over episodes (about 3× faster on CPU than vmapping the (C,) step).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from trafficjax.batching import columns
from trafficjax.ctm.fd import effective_speed
from trafficjax.metanet import equations as eq
from trafficjax.metanet.build import MetanetParams, build_network
from trafficjax.model import Model, StepFlows, StepInputs
from trafficjax.network import Network


@struct.dataclass
class MetanetState:
    vehicles: jax.Array  # (C, *B) veh in each segment
    speed_kmh: jax.Array  # (C, *B) segment space-mean speed v
    queue_veh: jax.Array  # (O, *B) veh waiting at each origin (point queues)
    step: jax.Array  # (*B) steps taken, for the time-varying destination density


def init_state(net: Network) -> MetanetState:
    """The scenario's initial densities and speeds (empty and free-flowing by default), no queues."""
    p: MetanetParams = net.model_params
    return MetanetState(
        vehicles=p.initial_vpkmpl * net.length_km * net.lanes,
        speed_kmh=p.initial_speed_kmh,
        queue_veh=jnp.zeros(net.topo.n_origins, jnp.float32),
        step=jnp.zeros((), jnp.int32),
    )


def _segment_and_origin_flows(net: Network, state: MetanetState, inputs: StepInputs, rho, limit):
    """Segment outflows q (C, *B) veh/h, target speeds V (C, *B) km/h, origin outflows (O, *B) veh/h."""
    p: MetanetParams = net.model_params
    lay, topo = p.layout, net.topo
    col = columns(state.vehicles)
    lanes, free, critical = col(net.lanes), col(net.free_speed_kmh), col(p.critical_vpkmpl)
    step_h = net.sim.dt_s / 3600.0
    # q = ρ·v·λ, never more than the segment holds; ramp signals and destination capacities cap
    # the last segment of their link.
    q = jnp.minimum(eq.segment_flow(rho, state.speed_kmh, lanes), state.vehicles / step_h)
    if lay.signal_mask.any():
        capacity = lanes * critical * free * jnp.exp(-1.0 / p.a)
        q = jnp.where(col(lay.signal_mask), jnp.minimum(q, inputs.green[lay.cell_signal] * capacity), q)
    cap = col(net.destination_capacity_vph[lay.cell_destination])
    q = jnp.where(col(lay.destination_mask), jnp.minimum(q, cap), q)
    target = eq.limited_speed(eq.equilibrium_speed(rho, free, critical, p.a), limit, p.alpha)
    # Mainstream origins feed their link's first segment; on-ramps the node they join.
    available = (state.queue_veh + inputs.arrivals_veh) / step_h  # d + w/T
    oc, first = topo.origin_cell, lay.onramp_first_cell
    main_flow = eq.mainstream_origin_flow(
        available, lanes[oc], state.speed_kmh[oc], (1.0 + p.alpha) * limit[oc], free[oc], critical[oc], p.a
    )
    rate = 1.0
    if topo.n_signals:
        rate = jnp.where(col(lay.onramp_signal_mask), inputs.green[lay.onramp_signal], 1.0)
    ramp_flow = eq.onramp_flow(
        available, rate, col(net.capacity_vphpl * net.lanes)[oc], rho[first], critical[first], col(p.max_vpkmpl)[first]
    )
    return q, target, jnp.where(col(lay.onramp), ramp_flow, main_flow)


def _neighbours(net: Network, state: MetanetState, q, origin_flow, rho):
    """What each segment exchanges with its neighbours (C, *B): inflow q_in (veh/h), upstream speed
    v_up (km/h), downstream density ρ_down (veh/km/lane) and the merging flow of the speed equation."""
    p: MetanetParams = net.model_params
    lay, topo = p.layout, net.topo
    col = columns(state.vehicles)
    v, critical = state.speed_kmh, col(p.critical_vpkmpl)
    # What reaches each segment (Kotsialos 2002): its upstream neighbour's flow, or at a node
    # Q_n = Σ q_in + q_onramp split by the turning rate; plus a mainstream origin's flow.
    up_mask = col(lay.up_mask)
    up_q = jnp.where(up_mask, q[lay.up_cells], 0.0)  # (C, K, *B)
    up_v = v[lay.up_cells]
    node_v, sum_q = eq.upstream_speed(up_q, up_v, up_mask)
    ramp_q = eq.slot_sum(jnp.where(col(lay.ramp_mask), origin_flow[lay.ramp_origins], 0.0))
    turning = col(jnp.where(lay.feed_mask, net.node_turning[lay.feed_node, lay.feed_slot], 1.0))
    from_origin = jnp.where(col(lay.origin_mask), origin_flow[lay.cell_origin], 0.0)
    inflow = turning * (sum_q + ramp_q) + from_origin
    # Upstream speed: the neighbour's, the flow-weighted virtual speed at a node, or none at an
    # origin (no convection).
    fed = col(lay.feed_mask) & (sum_q > 0)
    v_up = jnp.where(col(lay.prev_in_link), up_v[:, 0], jnp.where(fed, node_v, v))
    # Downstream density: the neighbour's, Σρ²/Σρ at a node, or the destination boundary.
    down_mask = col(lay.down_mask)
    down_rho = jnp.where(down_mask, rho[lay.down_cells], 0.0)  # (C, M, *B)
    t_s = state.step.astype(jnp.float32) * net.sim.dt_s
    given = jax.vmap(jnp.interp, in_axes=(None, 0, 0))(t_s, p.destination_time_s, p.destination_vpkmpl)
    beyond = eq.destination_density(rho, critical, given[lay.cell_destination])
    node_rho = eq.downstream_density(down_rho, down_mask)
    rho_down = jnp.where(col(topo.interior), down_rho[:, 0], jnp.where(col(lay.destination_mask), beyond, node_rho))
    merge_q = jnp.where(col(lay.minor_mask), q[lay.minor_cell], 0.0) + ramp_q
    return inflow, v_up, rho_down, merge_q


def step(net: Network, state: MetanetState, inputs: StepInputs) -> tuple[MetanetState, StepFlows]:
    """Advance one METANET step of ``net.sim.dt_s`` seconds (per-segment arrays (C, *B))."""
    p: MetanetParams = net.model_params
    lay, topo = p.layout, net.topo
    col = columns(state.vehicles)
    step_h = net.sim.dt_s / 3600.0
    length, lanes, free, critical = col(net.length_km), col(net.lanes), col(net.free_speed_kmh), col(p.critical_vpkmpl)
    rho = jnp.maximum(state.vehicles / (length * lanes), 0.0)
    v = state.speed_kmh

    # Speed limits: the compliance-blended limit, followed with non-compliance α (Hegyi 2005).
    limit = effective_speed(free, jnp.minimum(inputs.speed_limit_kmh, col(net.posted_limit_kmh)), net.compliance)
    q, target, origin_flow = _segment_and_origin_flows(net, state, inputs, rho, limit)

    inflow, v_up, rho_down, merge_q = _neighbours(net, state, q, origin_flow, rho)

    # Speed update (Messmer & Papageorgiou 1990; merging and lane-drop terms Kotsialos 2002).
    v_next = (
        v
        + eq.relaxation(v, target, step_h, p.tau_h)
        + eq.convection(v, v_up, step_h, length)
        - eq.anticipation(rho, rho_down, step_h, length, p.tau_h, p.eta_km2ph, p.kappa_vpkmpl)
        - eq.merging(v, rho, merge_q, step_h, length, lanes, p.delta, p.kappa_vpkmpl)
        - eq.lane_drop(v, rho, col(p.dropped_lanes), step_h, length, lanes, p.phi, critical)
    )
    bypass = col(lay.bypass)
    v_next = jnp.where(bypass, free, jnp.maximum(v_next, 0.0))

    inflow_veh, outflow_veh = inflow * step_h, q * step_h
    entered_veh = origin_flow * step_h
    occupied = rho > 1e-6
    speed_now = jnp.where(occupied, q / (jnp.where(occupied, rho, 1.0) * lanes), v)
    new_state = MetanetState(
        vehicles=state.vehicles + inflow_veh - outflow_veh,
        speed_kmh=v_next,
        queue_veh=state.queue_veh + inputs.arrivals_veh - entered_veh,
        step=state.step + 1,
    )
    flows = StepFlows(
        inflow_veh=inflow_veh,
        outflow_veh=outflow_veh,
        entered_veh=entered_veh,
        exited_veh=outflow_veh[topo.destination_cell],
        speed_kmh=jnp.where(bypass, free, speed_now),
        # Drivers aim at (1 + α)·limit (Hegyi 2005), never above the free speed.
        desired_speed_kmh=jnp.broadcast_to(jnp.minimum(free, (1.0 + p.alpha) * limit), speed_now.shape),
    )
    return new_state, flows


METANET = Model(name="metanet", init_state=init_state, step=step, build_network=build_network, batch_last=True)
