"""The peer-benchmark corridor, built the same way in trafficjax, UXsim and plain NumPy.

A freeway of ``12·scale`` km, 2 lanes, with four 1-lane on-ramps per 12 km section (at 2, 5, 8
and 10.5 km), all on one triangular fundamental diagram: free speed 100 km/h, jam density
150 veh/km/lane and a 1.5 s reaction time, i.e. UXsim's FD (wave speed w = 1/(τ·κ) = 16 km/h,
capacity Q = 1/(τ + 1/(u·κ)) ≈ 2,069 veh/h/lane). Merges give the mainline priority 2/3 (its
lane share), no gap acceptance and no capacity drop (UXsim has neither). Demand is constant for
the first 1,800 s of the 2,500 s horizon: mainline 2,600 veh/h, ramps 400, 400, 400 and 900
veh/h, which exceeds the 4,138 veh/h after the last merge and jams it.
"""

from __future__ import annotations

import numpy as np

SECTION_KM = 12.0
RAMPS_KM = (2.0, 5.0, 8.0, 10.5)
RAMP_KM = 0.5
LANES = 2
FREE_KMH = 100.0
JAM_VPKMPL = 150.0
REACTION_S = 1.5
WAVE_KMH = 3.6 / (REACTION_S * JAM_VPKMPL / 1000.0)  # w = 1/(τ·κ), m/s -> km/h
CAPACITY_VPHPL = 3600.0 / (REACTION_S + 1.0 / (FREE_KMH / 3.6 * JAM_VPKMPL / 1000.0))
MAIN_VPH = 2600.0
RAMP_VPH = (400.0, 400.0, 400.0, 900.0)
DEMAND_END_S = 1800.0
HORIZON_S = 2500.0
DT_S = 5.0
CELL_M = 200.0
PRIORITY_MAIN = 2.0 / 3.0


def _sections(scale: int):
    """Mainline pieces (id, length km) and ramps (id, position km, demand) along the corridor."""
    cuts = [s * SECTION_KM + r for s in range(scale) for r in RAMPS_KM]
    ends = [0.0, *cuts, scale * SECTION_KM]
    mains = [(f"m{i}", ends[i + 1] - ends[i]) for i in range(len(ends) - 1)]
    ramps = [(f"r{i}", cut, RAMP_VPH[i % len(RAMP_VPH)]) for i, cut in enumerate(cuts)]
    return mains, ramps


def scenario_dict(scale: int = 1) -> dict:
    """The corridor as a trafficjax scenario mapping (load with ``trafficjax.scenario.parse_scenario``)."""
    mains, ramps = _sections(scale)
    fluid = lambda vph: [[0, vph], [DEMAND_END_S - DT_S, vph], [DEMAND_END_S, 0]]  # noqa: E731 - steps t < end
    links = [{"id": m, "length_m": km * 1000.0} for m, km in mains]
    links += [{"id": r, "length_m": RAMP_KM * 1000.0, "lanes": 1} for r, _, _ in ramps]
    nodes = [
        {"from": [mains[i][0], r], "to": [mains[i + 1][0]], "priorities": [PRIORITY_MAIN, 1 - PRIORITY_MAIN]}
        for i, (r, _, _) in enumerate(ramps)
    ]
    return {
        "name": f"corridor_x{scale}",
        "description": "peer-benchmark corridor (benchmarks/corridor.py)",
        "simulation": {"time_step_s": DT_S, "cell_length_m": CELL_M, "control_interval_s": 60, "horizon_s": HORIZON_S},
        "link_defaults": {
            "lanes": LANES,
            "free_speed_kmh": FREE_KMH,
            "capacity_vphpl": CAPACITY_VPHPL,
            "jam_density_vpkmpl": JAM_VPKMPL,
        },
        "links": links,
        "nodes": nodes,
        "origins": [{"id": "main", "link": "m0"}] + [{"id": r, "link": r} for r, _, _ in ramps],
        "destinations": [{"link": mains[-1][0]}],
        "merge": {"gap_acceptance": {"enabled": False}, "capacity_drop": {"enabled": False}},
        "super_segments": "auto",
        "demand": {
            "default": "base",
            "patterns": {"base": {"main": fluid(MAIN_VPH), **{r: fluid(vph) for r, _, vph in ramps}}},
        },
    }


def uxsim_run(scale: int = 1, cpp: bool = False, deltan: int = 5, horizon_s: float = HORIZON_S) -> dict:
    """Simulate the corridor in UXsim; returns vehicles arrived and TTS (veh·h) over the horizon.

    TTS counts each vehicle from its departure (waiting at the origin included, as trafficjax's
    latent-demand delay does) to its arrival or the end of the horizon.
    """
    import uxsim

    world = uxsim.World(
        name="corridor",
        deltan=deltan,
        reaction_time=REACTION_S,
        tmax=horizon_s,
        print_mode=0,
        save_mode=0,
        show_mode=0,
        show_progress=0,
        random_seed=0,
        cpp=cpp,
    )
    mains, ramps = _sections(scale)
    u, kappa = FREE_KMH / 3.6, JAM_VPKMPL / 1000.0
    x = 0.0
    world.addNode("n0", 0.0, 0.0)
    for i, (m, km) in enumerate(mains):
        x += km * 1000.0
        world.addNode(f"n{i + 1}", x, 0.0)
        world.addLink(m, f"n{i}", f"n{i + 1}", km * 1000.0, u, jam_density_per_lane=kappa, number_of_lanes=LANES,
                      merge_priority=PRIORITY_MAIN)  # fmt: skip
    for i, (r, at_km, vph) in enumerate(ramps):
        world.addNode(f"o{r}", at_km * 1000.0, -RAMP_KM * 1000.0)
        world.addLink(r, f"o{r}", f"n{i + 1}", RAMP_KM * 1000.0, u, jam_density_per_lane=kappa, number_of_lanes=1,
                      merge_priority=1 - PRIORITY_MAIN)  # fmt: skip
        world.adddemand(f"o{r}", f"n{len(mains)}", 0, DEMAND_END_S, vph / 3600.0)
    world.adddemand("n0", f"n{len(mains)}", 0, DEMAND_END_S, MAIN_VPH / 3600.0)
    world.exec_simulation()
    arrived, time_s = 0.0, 0.0
    for veh in world.VEHICLES.values():
        depart = veh.departure_time * world.DELTAT
        if depart >= horizon_s:
            continue
        done = veh.state == "end" and veh.arrival_time >= 0
        end = veh.arrival_time * world.DELTAT if done else horizon_s  # both times are in UXsim steps
        arrived += world.DELTAN if done else 0.0
        time_s += world.DELTAN * (min(end, horizon_s) - depart)
    return {"VEHARR": arrived, "TTS": time_s / 3600.0}


def unsim_problem(scale: int = 1, horizon_s: float = HORIZON_S):
    """The corridor in UNsim (Seo 2026, a JAX link transmission model): ``(params, config)`` of
    ``unsim.unsim_diff.world_to_jax``.

    UNsim links have no lanes: each link gets the FD of its lane count directly, capacity
    ``LANES·Q`` (veh/s) and the wave speed w (m/s), from which UNsim derives the jam density
    ``LANES·κ``. Links are whole (LTM: one link, no cells), merges are UNsim's priority merge
    with the same 2/3 : 1/3 weights, origins are point queues at the ramps' upstream nodes and
    the destination is free.
    """
    import unsim
    from unsim.unsim_diff import world_to_jax

    world = unsim.World(name="corridor", deltat=DT_S, tmax=horizon_s, reaction_time=REACTION_S,
                        print_mode=0, save_mode=0, show_mode=0)  # fmt: skip
    mains, ramps = _sections(scale)
    u, w, q = FREE_KMH / 3.6, WAVE_KMH / 3.6, CAPACITY_VPHPL / 3600.0  # m/s, m/s, veh/s per lane
    x = 0.0
    world.addNode("n0", 0.0, 0.0)
    for i, (m, km) in enumerate(mains):
        x += km * 1000.0
        world.addNode(f"n{i + 1}", x, 0.0)
        world.addLink(m, f"n{i}", f"n{i + 1}", km * 1000.0, free_flow_speed=u, capacity=LANES * q,
                      backward_wave_speed=w, merge_priority=PRIORITY_MAIN)  # fmt: skip
    for i, (r, at_km, vph) in enumerate(ramps):
        world.addNode(f"o{r}", at_km * 1000.0, -RAMP_KM * 1000.0)
        world.addLink(r, f"o{r}", f"n{i + 1}", RAMP_KM * 1000.0, free_flow_speed=u, capacity=q,
                      backward_wave_speed=w, merge_priority=1 - PRIORITY_MAIN)  # fmt: skip
        world.adddemand(f"o{r}", f"n{len(mains)}", 0, DEMAND_END_S, vph / 3600.0)
    world.adddemand("n0", f"n{len(mains)}", 0, DEMAND_END_S, MAIN_VPH / 3600.0)
    return world_to_jax(world)


def unsim_measures(params, config, demand_scale=1.0, differentiable: bool = False) -> dict:
    """UNsim's vehicles arrived and TTS (veh·h: time on links plus waiting at origins) with all
    demand scaled by ``demand_scale``; pure JAX, so it can be jitted, vmapped and differentiated."""
    from unsim.unsim_diff import simulate, total_travel_time, trip_completed

    state = simulate(params._replace(demand_rate=params.demand_rate * demand_scale), config, differentiable)
    return {"VEHARR": trip_completed(state, config), "TTS": total_travel_time(state, config) / 3600.0}


class NumpyCTM:
    """A plain NumPy batched CTM of the corridor: the "write it yourself" baseline.

    Cells (B, C) with the same triangular FD, the merges by Daganzo's priority rule, origins
    as point queues, a free destination; a Python loop over time, NumPy over cells and batch.
    """

    def __init__(self, scale: int = 1):
        mains, ramps = _sections(scale)
        counts = [max(1, int(km * 1000.0 / CELL_M + 1e-9)) for _, km in mains]
        self.cell_km = np.concatenate([np.full(n, km / n) for (_, km), n in zip(mains, counts, strict=True)])
        self.n = len(self.cell_km)
        self.merge_cell = np.cumsum(counts)[:-1]  # first cell after each merge
        self.ramp_vph = np.array([vph for _, _, vph in ramps])
        self.ramp_cells = max(1, int(RAMP_KM * 1000.0 / CELL_M))
        self.ramp_km = RAMP_KM / self.ramp_cells

    def run(self, batch: int, horizon_s: float = HORIZON_S) -> dict:
        dt_h = DT_S / 3600.0
        q, w, jam = CAPACITY_VPHPL, WAVE_KMH, JAM_VPKMPL
        main = np.zeros((batch, self.n))  # veh per cell
        ramp = np.zeros((batch, len(self.ramp_vph), self.ramp_cells))
        queues = np.zeros((batch, 1 + len(self.ramp_vph)))
        arrived = np.zeros(batch)
        vht = np.zeros(batch)
        latent = np.zeros(batch)
        lane_km, ramp_lane_km = self.cell_km * LANES, self.ramp_km
        for k in range(round(horizon_s / DT_S)):
            t = k * DT_S
            rates = np.array([MAIN_VPH, *self.ramp_vph]) if t < DEMAND_END_S else np.zeros(1 + len(self.ramp_vph))
            vht += (main.sum(1) + ramp.sum((1, 2))) * dt_h
            latent += queues.sum(1) * dt_h
            queues += rates * dt_h
            rho, rho_r = main / lane_km, ramp / ramp_lane_km
            send = np.minimum(FREE_KMH * rho, q) * LANES
            recv = np.clip(w * (jam - rho), 0.0, q) * LANES
            send_r = np.minimum(FREE_KMH * rho_r, q)
            recv_r = np.clip(w * (jam - rho_r), 0.0, q)
            flow = np.minimum(send[:, :-1], recv[:, 1:])  # boundary c -> c+1 (merges fixed below)
            flow_r = np.minimum(send_r[..., :-1], recv_r[..., 1:])
            # Merges (Daganzo 1995): both pass if D_m + D_r <= S, else mid{D_i, S - D_j, p_i·S}.
            m_up, s_dn, d_r = send[:, self.merge_cell - 1], recv[:, self.merge_cell], send_r[..., -1]
            d_m = m_up
            p = PRIORITY_MAIN
            f_m = np.median(np.stack([d_m, s_dn - d_r, p * s_dn]), axis=0)
            f_r = np.median(np.stack([d_r, s_dn - d_m, (1 - p) * s_dn]), axis=0)
            free = d_m + d_r <= s_dn
            f_m, f_r = np.where(free, d_m, f_m), np.where(free, d_r, f_r)
            flow[:, self.merge_cell - 1] = f_m
            entered_m = np.minimum(queues[:, 0] / dt_h, recv[:, 0])
            entered_r = np.minimum(queues[:, 1:] / dt_h, recv_r[..., 0])
            exited = send[:, -1]
            inflow = np.concatenate([entered_m[:, None], flow], 1)
            inflow[:, self.merge_cell] += f_r
            outflow = np.concatenate([flow, exited[:, None]], 1)
            main += (inflow - outflow) * dt_h
            ramp_in = np.concatenate([entered_r[..., None], flow_r], -1)
            ramp_out = np.concatenate([flow_r, f_r[..., None]], -1)
            ramp += (ramp_in - ramp_out) * dt_h
            queues[:, 0] -= entered_m * dt_h
            queues[:, 1:] -= entered_r * dt_h
            arrived += exited * dt_h
        return {"VEHARR": float(arrived.mean()), "TTS": float((vht + latent).mean())}
