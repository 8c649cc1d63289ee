"""Multi-class CTM step: classes with their own PCE and free speeds share each cell's congested
branch, after Logghe & Immers (2008), "Multi-class kinematic wave theory of traffic flow",
TR-B 42(6), 523–541 (triangular case); our formulation, see docs/multiclass.md.

Per cell, class u has density ρ_u (veh/km/lane), PCE p_u and free speed v_u (``fd.class_free_speed``);
w and ρ_J (PCE/km/lane) are the cell's. With ρ̄ = Σ p_u ρ_u:

- equilibrium: class speeds min(v_u, U), U the largest speed with Σ p_u ρ_u min(v_u, U) ≤ w(ρ_J − ρ̄)
  (free: all at v_u; semi-congested: slow classes free, fast ones held at U; congested: all at U);
- the mixture is a triangle in PCE with v̄ = Σ p_u ρ_u v_u / ρ̄: demand D̄ = min(Σ p_u ρ_u v_u, Q(v̄)),
  supply S̄ = clip(w(ρ_J − ρ̄), 0, Q(v̄)), Q(v) = v·w·ρ_J / (v + w); v̄ is regularised to the fastest
  class speed in an empty cell (see ``MEAN_SPEED_WEIGHT_PCE``);
- boundary PCE flows follow the single-class rules (``nodes.node_flows``) on PCE; a cell's outflow
  is split by class in proportion to its equilibrium class PCE flows p_u ρ_u min(v_u, U); merges
  carry each input's own split; diverges split every class by the turning fractions (FIFO);
- origins are per-class point queues whose PCE entering, min(Σ p_u (n_u + a_u) / dt, S̄), is split
  in proportion to each class's waiting PCE.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from trafficjax.batching import add_all, class_sum, trailing
from trafficjax.ctm import fd
from trafficjax.ctm.nodes import Cells, boundaries, node_flows
from trafficjax.ctm.state import CTMState
from trafficjax.model import StepFlows, StepInputs
from trafficjax.network import Network

# PCE/km/lane of the fastest class mixed into v̄ = (Σ p_u ρ_u v_u + ε·max_u v_u) / (ρ̄ + ε): v̄ is the
# PCE-weighted mean free speed once a cell holds vehicles, the fastest class speed when it is
# empty (its supply then admits the fastest mixture), and continuous in between (derivatives).
MEAN_SPEED_WEIGHT_PCE = 1e-3
# An origin holding less than this many PCE (a round-off residue) sends none: its class split
# would divide by a waiting PCE whose square underflows float32, and its gradient would be NaN.
WAITING_FLOOR_PCE = 1e-6
HELD_SPEED_FLOOR_KMH = 1e-3  # U floored for the outflow split only: at jam the split tends to FIFO ∝ p_u ρ_u


def equilibrium_speed(pce_density, free_speed_kmh, wave_kmh, jam_pce):
    """The held speed U (C, *B) of Logghe & Immers (2008): the largest U with
    Σ_u p_u ρ_u min(v_u, U) ≤ w·(ρ_J − ρ̄), inf in the free regime.

    ``pce_density`` (K, C, *B) is p_u·ρ_u, ``free_speed_kmh`` (K, C, *B) v_u. g(U) = Σ p_u ρ_u min(v_u, U)
    is piecewise linear with breakpoints at the v_u, so U lies above the largest breakpoint
    U_lo with g(U_lo) ≤ w(ρ_J − ρ̄), on the segment of slope Σ_{v_u > U_lo} p_u ρ_u.
    """
    k = pce_density.shape[0]
    prho, v = [pce_density[u] for u in range(k)], [free_speed_kmh[u] for u in range(k)]
    room = jnp.maximum(wave_kmh * (jam_pce - add_all(prho)), 0.0)  # w(ρ_J − ρ̄), PCE/h/lane
    if k == 2:  # the same U in fewer operations (see ``_held_two``)
        return _held_two(prho, v, room)

    def g(speed):
        return add_all([prho[u] * jnp.minimum(v[u], speed) for u in range(k)])

    free = add_all([prho[u] * v[u] for u in range(k)]) <= room
    u_lo = functools.reduce(jnp.maximum, [jnp.where(g(v[u]) <= room, v[u], 0.0) for u in range(k)])
    slope = add_all([jnp.where(v[u] > u_lo, prho[u], 0.0) for u in range(k)])
    held = u_lo + (room - g(u_lo)) / jnp.maximum(slope, 1e-9)
    return jnp.where(free, jnp.inf, held)


def _held_two(prho, v, room):
    """``equilibrium_speed`` for two classes: g(U) is not above the room at the slower speed v_lo
    (semi-congested: U on the segment of slope p_fast·ρ_fast above v_lo) or it is (congested: U =
    room / ρ̄, from 0); g(v_fast) = Σ p_u ρ_u v_u is above the room outside the free regime, so v_fast
    is never U_lo. About half the operations of the general form, which keeps the fusion memory-
    bound: XLA's CPU backend splits a compute-bound one over its threads, and on two cores that
    split made the step slower (docs/multiclass.md, "Cost")."""
    lo = jnp.minimum(v[0], v[1])
    fast_pce = jnp.where(v[0] <= v[1], prho[1], prho[0])  # p_u ρ_u of the faster class (ties: no matter)
    g_lo = prho[0] * jnp.minimum(v[0], lo) + prho[1] * jnp.minimum(v[1], lo)
    free = prho[0] * v[0] + prho[1] * v[1] <= room
    semi = g_lo <= room
    u_lo = jnp.where(semi, lo, 0.0)
    slope = jnp.where(semi, fast_pce, prho[0] + prho[1])
    held = u_lo + (room - jnp.where(semi, g_lo, 0.0)) / jnp.maximum(slope, 1e-9)
    return jnp.where(free, jnp.inf, held)


def _by_class(xs):
    """The (K, C, *B) array of K (C, *B) arrays as selects on the class index: XLA's CPU loop
    fusions do not vectorise a concatenation (``jnp.stack``) computed inside them, and writing the
    split's class sum as adds (not a reduction, an XNNPACK kernel of its own) needs this to pay off
    (docs/multiclass.md, "Cost")."""
    index = jax.lax.broadcasted_iota(jnp.int32, (len(xs), *xs[0].shape), 0)
    out = xs[-1][None]
    for u in range(len(xs) - 2, -1, -1):
        out = jnp.where(index == u, xs[u][None], out)
    return out


def _cells_of(x, index):
    """x[:, index] of a (K, C, *B) array as K gathers on the leading axis (XLA's CPU gather on an
    inner axis is several times slower)."""
    return jnp.stack([x[u][index] for u in range(x.shape[0])])


def step_classes(net: Network, state: CTMState, inputs: StepInputs) -> tuple[CTMState, StepFlows]:
    """Advance one step of ``net.sim.dt_s`` seconds with K > 1 vehicle classes."""
    topo = net.topo
    bd = boundaries(topo)
    n_veh = state.class_vehicles  # (K, C, *B)
    k, batch = n_veh.shape[0], n_veh.shape[2:]
    col = functools.partial(trailing, n=len(batch))
    dt_h = net.sim.dt_s / 3600.0
    lanes, wave, jam = col(net.lanes), col(net.wave_speed_kmh), col(net.jam_density_vpkmpl)
    if inputs.capacity_factor is not None:  # stochastic CTM: f·Q and f·ρ_J (Sumalee et al. 2011)
        jam = jam * inputs.capacity_factor
    drop_epsilon = net.drop_epsilon if inputs.drop_epsilon is None else inputs.drop_epsilon
    lane_km = col(net.length_km * net.lanes)
    pce = trailing(net.class_pce, 1 + len(batch))  # (K, 1, ...)
    prho = pce * jnp.maximum(n_veh / lane_km, 0.0)  # p_u·ρ_u, PCE/km/lane
    rho_bar = class_sum(prho)
    speed_u = fd.class_free_speed(net, inputs.speed_limit_kmh, net.compliance)  # v_u (K, C, *B)
    free_flow = class_sum(prho * speed_u)  # Σ p_u ρ_u v_u, PCE/h/lane
    fastest = functools.reduce(jnp.maximum, [speed_u[u] for u in range(k)])
    v_bar = (free_flow + MEAN_SPEED_WEIGHT_PCE * fastest) / (rho_bar + MEAN_SPEED_WEIGHT_PCE)
    capacity = fd.limited_capacity(v_bar, wave, jam)  # Q(v̄), PCE/h/lane: the slow-vehicle effect
    send = jnp.minimum(free_flow, capacity) * lanes  # D̄, PCE/h
    receive = fd.receiving(rho_bar, wave, jam, capacity) * lanes  # S̄, PCE/h

    # Junctions, interior boundaries and destinations on PCE flows (the single-class rules).
    cells = Cells(send=send, receive=receive, capacity=capacity, speed=v_bar, rho=rho_bar, lanes=lanes)
    node_flow, _ = node_flows(net, bd, cells, inputs.green, drop_epsilon)
    inner = jnp.minimum(send[:-1], receive[1:])
    exited_pce = jnp.minimum(send[bd.destination_cell], col(net.destination_capacity_vph))
    zero = jnp.zeros((1, *batch), jnp.float32)
    outflow_pce = jnp.concatenate([inner, node_flow.reshape(-1, *batch), exited_pce, zero])[bd.out_src]

    # Each cell's outflow split by class ∝ its equilibrium class PCE flows p_u ρ_u min(v_u, U).
    held = jnp.maximum(equilibrium_speed(prho, speed_u, wave, jam), HELD_SPEED_FLOOR_KMH)
    class_flow = [prho[u] * jnp.minimum(speed_u[u], held) for u in range(k)]
    flow_pce = jnp.maximum(add_all(class_flow), 1e-12)
    split = _by_class([f / flow_pce for f in class_flow])
    # veh/h of each class; at most what the cell holds (a guard: the split keeps y_u·dt ≤ n_u under CFL)
    out_u = jnp.minimum(split * outflow_pce / pce, jnp.maximum(n_veh, 0.0) / dt_h)

    # Inflows: interior from the cell upstream; node outputs get Σ inputs (each its own split) × β.
    masked = jnp.where(col(topo.node_in_mask), _cells_of(out_u, bd.node_in), 0.0)  # (K, N, Kin, *B)
    node_out_u = masked.sum(axis=2)[:, :, None]  # (K, N, 1, *B)
    node_out_u = node_out_u * col(net.node_turning)  # (K, N, M, *B): FIFO, every class by β
    queue = state.class_queue_veh  # (K, O, *B)
    share = jnp.moveaxis(inputs.arrival_share, 1, 0)  # (K, O, *B)
    arrivals_u = share * inputs.arrivals_veh[None]
    waiting_pce = pce * (queue + arrivals_u)  # PCE
    waiting = waiting_pce.sum(axis=0)
    entered_pce = jnp.minimum(waiting / dt_h, receive[bd.origin_cell])
    queued = waiting > WAITING_FLOOR_PCE  # below it the split's derivative (∝ 1/waiting²) underflows to 0/0
    entered_u = jnp.where(queued, entered_pce * (queue + arrivals_u) / jnp.where(queued, waiting, 1.0), 0.0)
    entered_u = jnp.minimum(entered_u, (queue + arrivals_u) / dt_h)  # veh/h (round-off guard)
    zero_k = jnp.zeros((k, 1, *batch), jnp.float32)
    boundary_u = jnp.concatenate([out_u[:, :-1], node_out_u.reshape(k, -1, *batch), entered_u, zero_k], axis=1)
    inflow_u = _cells_of(boundary_u, bd.in_src)
    exited_u = _cells_of(out_u, bd.destination_cell)

    inflow_veh, outflow_veh = inflow_u * dt_h, out_u * dt_h
    entered_veh, exited_veh = entered_u * dt_h, exited_u * dt_h
    # Space-mean speed per class v_u = y_u·L / n_u, at most its free speed; the free speed when empty.
    occupied = n_veh > 1e-6
    speed_now = jnp.where(occupied, out_u * col(net.length_km) / jnp.where(occupied, n_veh, 1.0), speed_u)
    class_speed = jnp.minimum(speed_now, speed_u)
    total_veh = n_veh.sum(axis=0)
    any_veh = total_veh > 1e-6
    weight = jnp.where(any_veh, total_veh, 1.0)

    def vehicle_mean(x, empty):  # vehicle-weighted mean over classes; ``empty`` where the cell is empty
        return jnp.where(any_veh, (x * n_veh).sum(axis=0) / weight, empty)

    new_state = CTMState(
        class_vehicles=n_veh + inflow_veh - outflow_veh,
        class_queue_veh=queue + arrivals_u - entered_veh,
    )
    flows = StepFlows(
        inflow_veh=inflow_veh.sum(axis=0),
        outflow_veh=outflow_veh.sum(axis=0),
        entered_veh=entered_veh.sum(axis=0),
        exited_veh=exited_veh.sum(axis=0),
        speed_kmh=vehicle_mean(class_speed, v_bar),
        desired_speed_kmh=vehicle_mean(speed_u, v_bar),
        class_exited_veh=exited_veh,
        class_outflow_veh=outflow_veh,
        class_speed_kmh=class_speed,
        class_desired_speed_kmh=speed_u,
        class_inflow_veh=inflow_veh,
        class_entered_veh=entered_veh,
    )
    return new_state, flows


__all__ = ["equilibrium_speed", "step_classes"]
