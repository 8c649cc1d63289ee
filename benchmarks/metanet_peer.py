"""The ``hegyi2005`` METANET benchmark built in sym-metanet as CasADi functions (benchmarks/run.py).

Every number comes from trafficjax's own scenario file (``trafficjax/scenario/data/hegyi2005.yaml``,
read through ``trafficjax.load_scenario``), so both engines simulate the same network:

- links ``o1_s12`` and ``o1_s34`` (two 1 km segments each, joined by a 1→1 node, as in the
  scenario), the merge node with the metered on-ramp origin ``onramp`` (capacity = its link's
  lanes × capacity, 2,000 veh/h; metering rate 1), link ``l2`` (two segments) and a free
  destination; 2 lanes, v_free = 102 km/h, ρ_crit = 33.5, ρ_max = 180 veh/km/lane, a = 1.867;
- τ = 18 s, κ = 40 veh/km/lane, η = 60 km²/h, δ = 0.0122 (on-ramp merging, on), no lane drop
  (φ = 0: all links have 2 lanes), T = 10 s, 900 steps;
- the mainline as sym-metanet's ``MainstreamOrigin`` (Hegyi 2005) with its speed limit at
  (1 + α)·v_free, what trafficjax applies without control (α = 0.1), speeds kept ≥ 0;
- demand from the scenario's knots sampled at the start of each step (trafficjax's fluid
  arrivals), the scenario's initial densities and speeds, empty queues.

``step_function`` wraps sym-metanet's one-step ``F(x, u, d) -> x+`` (``engine.to_function``,
``compact=2``) as ``step(x, d) -> x+`` with the controls fixed and TTS = Σ_k T·(Σ ρ·L·λ + Σ w)
over the state at the start of each step (trafficjax's definition) carried as a last state entry.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

SCENARIO = "hegyi2005"
LINKS = ("o1_s12", "o1_s34", "l2")  # mainline links in order; the on-ramp joins before l2
ORIGIN_NAMES = {"mainline": "O_mainline", "onramp": "O_onramp"}


def _hegyi2005():
    import trafficjax as tj

    spec = tj.load_scenario(SCENARIO).spec
    m, links = spec.metanet, {lk.id: lk for lk in spec.links}
    pattern = spec.demand.patterns[spec.demand.default]
    return spec, m, links, pattern


class Peer(NamedTuple):
    """sym-metanet's ``hegyi2005``: the one-step function, its initial state and sizes."""

    step: Any  # casadi.Function step(x[15], d[2]) -> x_next[15]
    x0: np.ndarray  # (15,) initial state, layout in ``step_function``
    segments: int  # 6
    time_step_s: float  # T = 10 s


def demands(steps: int | None = None) -> np.ndarray:
    """(2, steps) demand veh/h of the mainline and the on-ramp at t = k·T (the scenario's knots)."""
    spec, m, _, pattern = _hegyi2005()
    steps = steps if steps is not None else round(spec.simulation.horizon_s / m.time_step_s)
    t_s = np.arange(steps) * m.time_step_s
    return np.stack([np.interp(t_s, *np.asarray(pattern[o], float).T) for o in ORIGIN_NAMES])


def step_function() -> Peer:
    """The one-step CasADi ``Function`` step(x[15], d[2]) -> x+[15] and the initial state.

    x = (ρ of the 6 segments veh/km/lane, v of the 6 segments km/h, queues w veh of the mainline
    and the on-ramp, TTS veh·h so far), in the order of sym-metanet's ``compact=2`` state vector.
    """
    import casadi as cs
    import sym_metanet as sm

    spec, m, links, _ = _hegyi2005()
    sm.engines.use("casadi", sym_type="SX")
    seg_km = m.segment_length_m / 1000.0
    built = {}
    for lid in LINKS:
        lk = links[lid]
        n = round(lk.length_m / m.segment_length_m)
        built[lid] = sm.Link[cs.SX](
            n, lk.lanes, seg_km, m.max_density_vpkmpl, m.critical_density_vpkmpl, lk.free_speed_kmh, m.a, name=lid
        )
    ramp_link = links["onramp"]
    mainline = sm.MainstreamOrigin[cs.SX](name=ORIGIN_NAMES["mainline"])
    onramp = sm.MeteredOnRamp[cs.SX](ramp_link.lanes * ramp_link.capacity_vphpl, name=ORIGIN_NAMES["onramp"])
    nodes = [sm.Node(name=f"N{i}") for i in range(len(LINKS) + 1)]
    path = [nodes[0]]
    for lid, node in zip(LINKS, nodes[1:], strict=True):
        path += [built[lid], node]
    net = sm.Network(name=SCENARIO).add_path(origin=mainline, path=path, destination=sm.Destination[cs.SX](name="D"))
    net.add_origin(onramp, nodes[LINKS.index("l2")])
    net.is_valid(raises=True)
    step_h = m.time_step_s / 3600.0
    net.step(
        T=step_h, tau=m.tau_s / 3600.0, eta=m.eta_km2ph, kappa=m.kappa_vpkmpl, delta=m.delta, positive_next_speed=True
    )
    F = sm.engine.to_function(net=net, compact=2, T=step_h)  # (x[14], u[2], d[2]) -> x+[14]

    # Initial state by symbol name (rho_<link>_<i>, v_<link>_<i>, w_<origin>), as F orders it.
    x_names = [str(s) for s in cs.vertsplit(F.sx_in(0))]
    u_names = [str(s) for s in cs.vertsplit(F.sx_in(1))]
    d_names = [str(s) for s in cs.vertsplit(F.sx_in(2))]
    assert d_names == [f"d_{ORIGIN_NAMES[o]}" for o in ORIGIN_NAMES], d_names
    initial, lane_km = {}, {}
    for lid in LINKS:
        for i, (rho, v) in enumerate(zip(m.initial_density_vpkmpl[lid], m.initial_speed_kmh[lid], strict=True)):
            initial[f"rho_{lid}_{i}"], initial[f"v_{lid}_{i}"] = rho, v
            lane_km[f"rho_{lid}_{i}"] = links[lid].lanes * seg_km
    x0 = np.array([initial.get(name, 0.0) for name in x_names] + [0.0])  # queues and TTS start at 0
    controls = {f"v_ctrl_{ORIGIN_NAMES['mainline']}": (1.0 + m.alpha) * links[LINKS[0]].free_speed_kmh}
    controls[f"r_{ORIGIN_NAMES['onramp']}"] = 1.0
    u = cs.DM([controls[name] for name in u_names])

    x = cs.SX.sym("x", len(x_names) + 1)
    d = cs.SX.sym("d", len(d_names))
    vehicles = sum(lane_km.get(name, 0.0) * x[i] for i, name in enumerate(x_names))  # Σ ρ·L·λ
    queues = sum(x[i] for i, name in enumerate(x_names) if name.startswith("w_"))
    tts_next = x[-1] + step_h * (vehicles + queues)
    step = cs.Function("hegyi2005_step", [x, d], [cs.vertcat(F(x[:-1], u, d), tts_next)], ["x", "d"], ["x_next"])
    return Peer(step, x0, len(lane_km), m.time_step_s)


def loop_episode(step, x0: np.ndarray, d: np.ndarray) -> float:
    """One episode as a Python loop of one-step calls; returns TTS (veh·h)."""
    x = x0
    for k in range(d.shape[1]):
        x = step(x, d[:, k])
    return float(x[-1])


def mapaccum_function(step, steps: int, batch: int = 1, threads: int = 1):
    """One episode as one call: ``step.mapaccum`` over the horizon, returning only the final state
    (TTS in it; converting all 900 states to NumPy took longer than the simulation), so
    episode(x0 (15,), D (2, steps)) -> x_end (15,). For ``batch`` > 1 its ``.map(batch)`` over
    (15, batch) initial states and (2, steps·batch) demands, on ``threads`` threads."""
    import casadi as cs

    trajectory = step.mapaccum("hegyi2005_trajectory", steps)
    x0, d = cs.MX.sym("x0", step.size1_in(0)), cs.MX.sym("d", step.size1_in(1), steps)
    episode = cs.Function("hegyi2005_episode", [x0, d], [trajectory(x0, d)[:, -1]], ["x0", "d"], ["x_end"])
    if batch == 1:
        return episode
    return episode.map(batch, "thread", threads) if threads > 1 else episode.map(batch)
