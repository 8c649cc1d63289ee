"""METANET step (Messmer & Papageorgiou 1990; Kotsialos et al. 2002; Hegyi et al. 2005), with
vehicle classes after Deo, De Schutter & Hegyi (2009) (``metanet.classes``, docs/metanet.md).

The state holds vehicles per segment (so every flow leaves one place and enters another and
vehicles are conserved exactly), the segment speeds and the origin queues; with classes, each
per class (``MetanetClassState``). Each segment reads its neighbours (inside a link, or across a
node) through the static index arrays of ``MetanetLayout``, one gather each; nothing scatters.

``step`` also takes states and inputs with trailing batch axes (``vehicles`` (C, *B),
``Model.batch_last``): the batched rollout keeps episodes last, where per-segment work
vectorises over episodes (about 3× faster on CPU than vmapping the (C,) step). One step runs
every class on a leading class axis (K, C, *B); the single-class state is that with K = 1.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from trafficjax.batching import class_sum, columns, trailing
from trafficjax.metanet import equations as eq
from trafficjax.metanet.build import MetanetParams, build_network
from trafficjax.metanet.classes import cap_pce, class_speeds, effective_density, mix, split
from trafficjax.model import Model, StepFlows, StepInputs
from trafficjax.network import Network


@struct.dataclass
class MetanetState:
    vehicles: jax.Array  # (C, *B) veh in each segment
    speed_kmh: jax.Array  # (C, *B) segment space-mean speed v
    queue_veh: jax.Array  # (O, *B) veh waiting at each origin (point queues)
    step: jax.Array  # (*B) steps taken, for the time-varying destination density


@struct.dataclass
class MetanetClassState:
    """The state of a network with vehicle classes; ``vehicles``, ``queue_veh`` and ``speed_kmh``
    are the totals (the space-mean speed Σ n_u·v_u / Σ n_u). ``class_axis`` (static) is where the
    class axis sits: 0 inside the model, 1 in a batch-first output (B, K, C)."""

    class_vehicles: jax.Array  # (K, C, *B) veh of each class in each segment
    class_speed_kmh: jax.Array  # (K, C, *B) speed v_u of each class in each segment
    class_queue_veh: jax.Array  # (K, O, *B) veh of each class waiting at each origin
    step: jax.Array  # (*B) steps taken
    class_axis: int = struct.field(pytree_node=False, default=0)

    @property
    def vehicles(self) -> jax.Array:
        return jnp.moveaxis(self.class_vehicles, self.class_axis, 0).sum(axis=0)

    @property
    def queue_veh(self) -> jax.Array:
        return jnp.moveaxis(self.class_queue_veh, self.class_axis, 0).sum(axis=0)

    @property
    def speed_kmh(self) -> jax.Array:
        n = jnp.maximum(jnp.moveaxis(self.class_vehicles, self.class_axis, 0), 0.0)
        return mix(jnp.moveaxis(self.class_speed_kmh, self.class_axis, 0), n)


def init_state(net: Network) -> MetanetState | MetanetClassState:
    """The scenario's initial densities and speeds (empty and free-flowing by default), no queues.
    With classes the initial vehicles are of the first class, and each class starts at most at
    its own desired speed."""
    p: MetanetParams = net.model_params
    vehicles = p.initial_vpkmpl * net.length_km * net.lanes
    topo = net.topo
    if not topo.has_classes:
        return MetanetState(
            vehicles=vehicles,
            speed_kmh=p.initial_speed_kmh,
            queue_veh=jnp.zeros(topo.n_origins, jnp.float32),
            step=jnp.zeros((), jnp.int32),
        )
    k = topo.n_classes
    return MetanetClassState(
        class_vehicles=jnp.zeros((k, topo.n_cells), jnp.float32).at[0].set(vehicles),
        class_speed_kmh=jnp.minimum(p.initial_speed_kmh, jnp.minimum(net.class_speed_kmh, net.zone_speed_kmh)),
        class_queue_veh=jnp.zeros((k, topo.n_origins), jnp.float32),
        step=jnp.zeros((), jnp.int32),
    )


def _class_arrivals(inputs: StepInputs, k: int):
    """Arrivals (K, O, *B) of each class: the total split by ``arrival_share`` (O, K, *B)."""
    if inputs.arrival_share is None:
        if k > 1:
            raise ValueError(f"a network with {k} vehicle classes needs StepInputs.arrival_share")
        return inputs.arrivals_veh[None]
    return jnp.moveaxis(inputs.arrival_share, 1, 0) * inputs.arrivals_veh[None]


def _segment_and_origin_flows(net: Network, n, v, queue, arrivals, green, speeds, rho, rho_bar, pce):
    """Class flows q (K, C, *B) veh/h, class targets V (K, C, *B) km/h and class origin flows
    (K, O, *B) veh/h (ramp signals, destinations and origins meter PCE)."""
    p: MetanetParams = net.model_params
    lay, topo = p.layout, net.topo
    col = columns(n[0])
    lanes, free, critical = col(net.lanes), col(net.free_speed_kmh), col(p.critical_vpkmpl)
    step_h = net.sim.dt_s / 3600.0
    in_force, base = speeds
    # q_u = ρ_u·v_u·λ (Deo 2009), never more than the segment holds; ramp signals and destination
    # capacities cap the PCE flow Σ p_u·q_u of the last segment of their link.
    q = jnp.minimum(eq.segment_flow(rho, v, lanes), n / step_h)
    if lay.signal_mask.any():
        capacity = lanes * critical * free * jnp.exp(-1.0 / p.a)
        q = jnp.where(col(lay.signal_mask), cap_pce(q, pce, green[lay.cell_signal] * capacity), q)
    cap = col(net.destination_capacity_vph[lay.cell_destination])
    q = jnp.where(col(lay.destination_mask), cap_pce(q, pce, cap), q)
    # V_u = min(b_u·exp(−(1/a)(ρ̄/ρ_crit)^a), (1 + α)·f_u) (Deo 2009 on ρ̄; Hegyi 2005 limit form).
    target = eq.limited_speed(eq.equilibrium_speed(rho_bar, base, critical, p.a), in_force, p.alpha)
    # Origins meter PCE (d + w/T in PCE) and release every class in proportion to what waits.
    available = jnp.maximum(queue + arrivals, 0.0) / step_h  # (K, O, *B); a round-off deficit sends none
    pce_available = class_sum(pce * available)
    oc, first = topo.origin_cell, lay.onramp_first_cell
    weight = pce * (n[:, oc] + available * step_h)  # the PCE about to share the first segment
    main_flow = eq.mainstream_origin_flow(
        pce_available,
        lanes[oc],
        mix(v[:, oc], pce * n[:, oc]),  # v_1: the first segment's PCE-weighted speed
        mix((1.0 + p.alpha) * in_force[:, oc], weight),
        mix(base[:, oc], weight),
        critical[oc],
        p.a,
    )
    rate = 1.0
    if topo.n_signals:
        rate = jnp.where(col(lay.onramp_signal_mask), green[lay.onramp_signal], 1.0)
    ramp_flow = eq.onramp_flow(
        pce_available,
        rate,
        col(net.capacity_vphpl * net.lanes)[oc],
        rho_bar[first],
        critical[first],
        col(p.max_vpkmpl)[first],
    )
    return q, target, split(jnp.where(col(lay.onramp), ramp_flow, main_flow), available, pce)


def _class_neighbours(net: Network, q, v, origin_flow, weight):
    """What one class's segments receive (C, *B): inflow q_in (veh/h), upstream speed v_up (km/h)
    and the on-ramp flow joining at the node (veh/h). Turning rates apply to every class alike,
    so a diverge is FIFO per class; a node passes each class's Σ q_in + q_onramp. The node's
    virtual speed weighs the class's speeds on the incoming links by ``weight``, the links' PCE
    flow (C, *B) of all classes, so classes with equal parameters keep equal speeds."""
    p: MetanetParams = net.model_params
    lay = p.layout
    col = columns(q)
    # What reaches each segment (Kotsialos 2002): its upstream neighbour's flow, or at a node
    # Q_n = Σ q_in + q_onramp split by the turning rate; plus a mainstream origin's flow.
    up_mask = col(lay.up_mask)
    up_q = jnp.where(up_mask, q[lay.up_cells], 0.0)  # (C, K, *B)
    up_v = v[lay.up_cells]
    node_v, sum_weight = eq.upstream_speed(weight[lay.up_cells], up_v, up_mask)
    sum_q = eq.slot_sum(up_q)
    ramp_q = eq.slot_sum(jnp.where(col(lay.ramp_mask), origin_flow[lay.ramp_origins], 0.0))
    turning = col(jnp.where(lay.feed_mask, net.node_turning[lay.feed_node, lay.feed_slot], 1.0))
    from_origin = jnp.where(col(lay.origin_mask), origin_flow[lay.cell_origin], 0.0)
    inflow = turning * (sum_q + ramp_q) + from_origin
    # Upstream speed: the neighbour's, the flow-weighted virtual speed at a node, or none at an
    # origin or where nothing arrives (no convection).
    fed = col(lay.feed_mask) & (sum_weight > 0)
    v_up = jnp.where(col(lay.prev_in_link), up_v[:, 0], jnp.where(fed, node_v, v))
    return inflow, v_up, ramp_q


def _downstream_density(net: Network, rho_bar, step):
    """Downstream PCE density (C, *B) of the anticipation term: the neighbour's, Σρ̄²/Σρ̄ at a node,
    or the destination boundary (Kotsialos 2002, on ρ̄)."""
    p: MetanetParams = net.model_params
    lay, topo = p.layout, net.topo
    col = columns(rho_bar)
    down_mask = col(lay.down_mask)
    down_rho = jnp.where(down_mask, rho_bar[lay.down_cells], 0.0)  # (C, M, *B)
    t_s = step.astype(jnp.float32) * net.sim.dt_s
    given = jax.vmap(jnp.interp, in_axes=(None, 0, 0))(t_s, p.destination_time_s, p.destination_vpkmpl)
    beyond = eq.destination_density(rho_bar, col(p.critical_vpkmpl), given[lay.cell_destination])
    node_rho = eq.downstream_density(down_rho, down_mask)
    return jnp.where(col(topo.interior), down_rho[:, 0], jnp.where(col(lay.destination_mask), beyond, node_rho))


def step_classes(net: Network, state: MetanetClassState, inputs: StepInputs) -> tuple[MetanetClassState, StepFlows]:
    """Advance every class one METANET step (per-class arrays (K, C, *B)); K = 1 is ``step``."""
    p: MetanetParams = net.model_params
    lay, topo = p.layout, net.topo
    n, v = state.class_vehicles, state.class_speed_kmh
    k = n.shape[0]
    col = columns(n[0])
    step_h = net.sim.dt_s / 3600.0
    length, lanes, free, critical = col(net.length_km), col(net.lanes), col(net.free_speed_kmh), col(p.critical_vpkmpl)
    pce = trailing(net.class_pce, n.ndim - 1) if topo.has_classes else jnp.ones((1,) + (1,) * (n.ndim - 1))
    rho = jnp.maximum(n / (length * lanes), 0.0)  # ρ_u
    rho_bar = effective_density(rho, pce)

    # Each class's speed in force f_u and the free speed b_u of its speed law (classes.class_speeds).
    speeds = class_speeds(net, inputs.speed_limit_kmh, net.compliance)
    arrivals = _class_arrivals(inputs, k)
    q, target, origin_flow = _segment_and_origin_flows(
        net, n, v, state.class_queue_veh, arrivals, inputs.green, speeds, rho, rho_bar, pce
    )
    pce_q = class_sum(pce * q)
    # Class by class (K is small and static): the same gathers as one class, K times.
    per_class = [_class_neighbours(net, q[u], v[u], origin_flow[u], pce_q) for u in range(k)]
    inflow, v_up, ramp_q = (jnp.stack(x) for x in zip(*per_class, strict=True))
    rho_down = _downstream_density(net, rho_bar, state.step)
    merge_q = jnp.where(col(lay.minor_mask), pce_q[lay.minor_cell], 0.0) + class_sum(pce * ramp_q)

    # Speed update per class (Messmer & Papageorgiou 1990; Deo 2009: anticipation, merging and
    # lane drop on ρ̄; merging and lane-drop terms Kotsialos 2002).
    v_next = (
        v
        + eq.relaxation(v, target, step_h, p.tau_h)
        + eq.convection(v, v_up, step_h, length)
        - eq.anticipation(rho_bar, rho_down, step_h, length, p.tau_h, p.eta_km2ph, p.kappa_vpkmpl)
        - eq.merging(v, rho_bar, merge_q, step_h, length, lanes, p.delta, p.kappa_vpkmpl)
        - eq.lane_drop(v, rho_bar, col(p.dropped_lanes), step_h, length, lanes, p.phi, critical)
    )
    bypass = col(lay.bypass)
    in_force, base = speeds
    v_next = jnp.where(bypass, base, jnp.maximum(v_next, 0.0))

    inflow_veh, outflow_veh, entered_veh = inflow * step_h, q * step_h, origin_flow * step_h
    new_state = state.replace(
        class_vehicles=n + inflow_veh - outflow_veh,
        class_speed_kmh=v_next,
        class_queue_veh=state.class_queue_veh + arrivals - entered_veh,
        step=state.step + 1,
    )
    occupied = rho > 1e-6
    class_speed = jnp.where(occupied, q / (jnp.where(occupied, rho, 1.0) * lanes), v)
    rho_all, q_all = class_sum(rho), class_sum(q)
    occupied = rho_all > 1e-6
    speed_now = jnp.where(occupied, q_all / (jnp.where(occupied, rho_all, 1.0) * lanes), mix(v, jnp.maximum(n, 0.0)))
    # Drivers aim at (1 + α)·f_u (Hegyi 2005), never above their own free speed b_u.
    desired = jnp.broadcast_to(jnp.minimum(base, (1.0 + p.alpha) * in_force), class_speed.shape)
    exited = outflow_veh[:, topo.destination_cell]
    per_class = {}
    if k > 1:
        per_class = dict(
            class_exited_veh=exited,
            class_outflow_veh=outflow_veh,
            class_speed_kmh=jnp.where(bypass, base, class_speed),
            class_desired_speed_kmh=desired,
            class_inflow_veh=inflow_veh,
            class_entered_veh=entered_veh,
        )
    flows = StepFlows(
        inflow_veh=class_sum(inflow_veh),
        outflow_veh=class_sum(outflow_veh),
        entered_veh=class_sum(entered_veh),
        exited_veh=class_sum(exited),
        speed_kmh=jnp.where(bypass, free, speed_now),
        desired_speed_kmh=mix(desired, jnp.maximum(n, 0.0)),
        **per_class,
    )
    return new_state, flows


def step(net: Network, state, inputs: StepInputs):
    """Advance one METANET step of ``net.sim.dt_s`` seconds (per-segment arrays (C, *B)); a state
    with classes advances every class (``step_classes``)."""
    if isinstance(state, MetanetClassState):
        return step_classes(net, state, inputs)
    one = MetanetClassState(state.vehicles[None], state.speed_kmh[None], state.queue_veh[None], state.step)
    new, flows = step_classes(net, one, inputs)
    return MetanetState(new.class_vehicles[0], new.class_speed_kmh[0], new.class_queue_veh[0], new.step), flows


METANET = Model(name="metanet", init_state=init_state, step=step, build_network=build_network, batch_last=True)
