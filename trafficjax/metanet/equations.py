"""METANET equations as small pure functions (Messmer & Papageorgiou 1990, Transp. Plan. Technol. 14;
Kotsialos et al. 2002, IEEE T-ITS 3(4); speed limits and origins after Hegyi, De Schutter &
Hellendoorn 2005, TR-C 13(3)).

Units: densities veh/km/lane, speeds km/h, flows veh/h, lengths km, times h (``*_h``), η km²/h.
Speed terms return the change of the segment speed over one step, so
v(k+1) = v + relaxation + convection − anticipation − merging − lane_drop.
"""

import jax.numpy as jnp

from trafficjax.batching import add_all


def slot_sum(x):
    """Σ_k x[:, k] of a (C, K, *B) array as explicit adds: XLA fuses them, a reduce it does not."""
    return add_all([x[:, k] for k in range(x.shape[1])])


def equilibrium_speed(rho, free_speed_kmh, critical_vpkmpl, a):
    """V(ρ) = v_free·exp(−(1/a)·(ρ/ρ_crit)^a) (Messmer & Papageorgiou 1990; Kotsialos 2002)."""
    ratio = jnp.maximum(rho / critical_vpkmpl, 1e-30)  # (ρ/ρ_crit)^a as exp(a·ln): vectorises on CPU
    return free_speed_kmh * jnp.exp(-jnp.exp(a * jnp.log(ratio)) / a)


def limited_speed(v_equilibrium_kmh, limit_kmh, alpha):
    """Speed-limited target V = min(V(ρ), (1 + α)·v_ctrl), α the non-compliance (Hegyi 2005)."""
    return jnp.minimum(v_equilibrium_kmh, (1.0 + alpha) * limit_kmh)


def segment_flow(rho, speed_kmh, lanes):
    """Flow leaving a segment q = ρ·v·λ in veh/h (Messmer & Papageorgiou 1990)."""
    return rho * speed_kmh * lanes


def relaxation(speed_kmh, target_kmh, step_h, tau_h):
    """Drivers adapt to the target speed: T/τ·(V − v) (Messmer & Papageorgiou 1990)."""
    return step_h / tau_h * (target_kmh - speed_kmh)


def convection(speed_kmh, upstream_speed_kmh, step_h, length_km):
    """Vehicles arriving with the upstream speed: T/L·v·(v_up − v) (Messmer & Papageorgiou 1990)."""
    return step_h / length_km * speed_kmh * (upstream_speed_kmh - speed_kmh)


def anticipation(rho, downstream_rho, step_h, length_km, tau_h, eta_km2ph, kappa_vpkmpl):
    """Drivers slow for denser traffic ahead: η·T/(τ·L)·(ρ_down − ρ)/(ρ + κ) (subtracted;
    Messmer & Papageorgiou 1990)."""
    return eta_km2ph * step_h / (tau_h * length_km) * (downstream_rho - rho) / (rho + kappa_vpkmpl)


def merging(speed_kmh, rho, ramp_flow_vph, step_h, length_km, lanes, delta, kappa_vpkmpl):
    """Speed lost to vehicles merging from an on-ramp: δ·T·q_ramp·v/(L·λ·(ρ + κ)) on the segment
    after the on-ramp (subtracted; Kotsialos 2002)."""
    return delta * step_h * ramp_flow_vph * speed_kmh / (length_km * lanes * (rho + kappa_vpkmpl))


def lane_drop(speed_kmh, rho, dropped_lanes, step_h, length_km, lanes, phi, critical_vpkmpl):
    """Speed lost to weaving before a lane drop of Δλ lanes: φ·T·Δλ·ρ·v²/(L·λ·ρ_crit)
    (subtracted; Kotsialos 2002)."""
    return phi * step_h * dropped_lanes * rho * speed_kmh**2 / (length_km * lanes * critical_vpkmpl)


def upstream_speed(flows_vph, speeds_kmh, mask):
    """Virtual speed entering a node's outgoing links: Σ v_μ·q_μ / Σ q_μ over the incoming links'
    last segments (Kotsialos 2002). (C, K, *B) flows, speeds, mask → (speed, Σ q), each (C, *B);
    the speed is meaningless where Σ q = 0 and the caller falls back to no convection there.
    """
    q = jnp.where(mask, flows_vph, 0.0)
    total = slot_sum(q)
    return slot_sum(q * speeds_kmh) / jnp.maximum(total, 1e-9), total


def downstream_density(rho_out, mask):
    """Virtual density ahead of a node's incoming links: Σ ρ_m² / Σ ρ_m over the outgoing links'
    first segments (Kotsialos 2002); 0 when they are empty. (C, M, *B) → (C, *B)."""
    rho = jnp.where(mask, rho_out, 0.0)
    return slot_sum(rho**2) / jnp.maximum(slot_sum(rho), 1e-9)


def destination_density(rho_last, critical_vpkmpl, given_vpkmpl):
    """Density beyond a destination: max(min(ρ_last, ρ_crit), ρ_given) — free outflow unless a
    congested downstream profile is given (Kotsialos 2002; 0 given = free)."""
    return jnp.maximum(jnp.minimum(rho_last, critical_vpkmpl), given_vpkmpl)


def mainstream_origin_flow(available_vph, lanes, first_speed_kmh, limit_kmh, free_speed_kmh, critical_vpkmpl, a):
    """Mainstream origin outflow limited by the first segment (Hegyi 2005):
    q_o = min(d + w/T, q_lim) with v_lim = min(limit, v_1) and
    q_lim = λ·ρ_crit·V_c if v_lim ≥ V_c = min(V(ρ_crit), limit), else λ·v_lim·ρ_crit·(−a·ln(v_lim/v_free))^{1/a},
    the flow of the equilibrium state whose speed is v_lim. ``available_vph`` is d + w/T.
    """
    critical_speed = jnp.minimum(free_speed_kmh * jnp.exp(-1.0 / a), limit_kmh)
    v_lim = jnp.minimum(limit_kmh, first_speed_kmh)
    congested = v_lim < critical_speed
    ratio = jnp.clip(jnp.where(congested, v_lim, 0.5 * free_speed_kmh) / free_speed_kmh, 1e-9, 1.0 - 1e-6)
    root = jnp.exp(jnp.log(-a * jnp.log(ratio)) / a)  # (−a·ln ratio)^{1/a} as exp(ln/a): vectorises on CPU
    q_speed = lanes * v_lim * critical_vpkmpl * root
    q_cap = lanes * critical_vpkmpl * critical_speed
    return jnp.minimum(available_vph, jnp.where(congested, jnp.maximum(q_speed, 0.0), q_cap))


def onramp_flow(available_vph, rate, capacity_vph, rho_first, critical_vpkmpl, max_vpkmpl):
    """Metered on-ramp outflow q = min(d + w/T, C·min(r, (ρ_max − ρ_1)/(ρ_max − ρ_crit))) (Hegyi et
    al. 2005, eq. 6), ρ_1 the first segment after the ramp; never negative. The metering rate r
    caps the flow at r·C, as a signal does in the CTM; demand below r·C passes whole (unlike
    Kotsialos 2002's r·min(d + w/T, …); see docs/controllers.md)."""
    room = jnp.clip((max_vpkmpl - rho_first) / (max_vpkmpl - critical_vpkmpl), 0.0, 1.0)
    return jnp.minimum(available_vph, capacity_vph * jnp.minimum(rate, room))
