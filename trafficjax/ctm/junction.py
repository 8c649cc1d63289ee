"""Junction rules: priority merge, FIFO diverge, gap acceptance and capacity drop.

Node arrays are (N, K, *B) over input slots and (N, M, *B) over output slots (flows in veh/h),
with optional trailing batch axes ``B``; parameters broadcast against them. Slot axes are tiny
(K, M ≤ a few), so sums and extremes over slots are unrolled into elementwise operations
instead of reductions over a short axis.
"""

import functools

import jax.numpy as jnp

from trafficjax.batching import add_all, trailing


def _slots(x) -> list:
    """The slot columns x[:, k] of an (N, K, ...) array."""
    return [x[:, k] for k in range(x.shape[1])]


def slot_sum(x):
    """Σ_k x[:, k] of an (N, K, ...) array, as K − 1 elementwise additions."""
    return add_all(_slots(x))


def priority_merge(demand, priority, supply):
    """Allocate ``supply`` (N, *B) among inputs with ``demand`` (N, K, *B) by priority shares (N, K).

    If Σ D ≤ S every input passes; otherwise input i gets min(D_i, θ·p_i) with θ chosen so the
    flows sum to S. For two inputs this is Daganzo's (1995, TR-B 29(2)) median rule
    mid{D_i, S − D_j, p_i·S}; for more it is its natural water-filling generalisation.
    """
    d, p = _slots(demand), _slots(jnp.asarray(priority))
    slots = range(len(d))
    # θ_k = D_k / p_k; padded slots carry priority 0 and demand 0.
    ratio = [jnp.where(p[k] > 0, d[k] / jnp.where(p[k] > 0, p[k], 1.0), 0.0) for k in slots]

    def passed(theta):  # g(θ) = Σ_k min(D_k, θ·p_k)
        return add_all([jnp.minimum(d[k], theta * p[k]) for k in slots])

    # θ_lo: the largest breakpoint θ_k with g(θ_k) ≤ S (0 if none); g is linear above it.
    theta_lo = functools.reduce(jnp.maximum, [jnp.where(passed(r) <= supply, r, 0.0) for r in ratio])
    open_share = add_all([jnp.where(ratio[k] > theta_lo, p[k], 0.0) for k in slots])
    theta = theta_lo + (supply - passed(theta_lo)) / jnp.maximum(open_share, 1e-12)
    free = add_all(d) <= supply
    return jnp.stack([jnp.where(free, d[k], jnp.minimum(d[k], theta * p[k])) for k in slots], axis=1)


def diverge_supply(supply_out, turning, mask):
    """Largest total flow the outputs admit under FIFO: min_m S_m / β_m (Daganzo 1995)."""
    ok = trailing(mask, jnp.ndim(supply_out) - jnp.ndim(mask)) & (turning > 0)  # a static mask stays constant
    bound = jnp.where(ok, supply_out / jnp.where(ok, turning, 1.0), jnp.inf)
    return functools.reduce(jnp.minimum, _slots(bound))


def capacity_drop(supply, capacity, density_up, critical_up, epsilon, band):
    """Discharge min(S, (1 − ε·σ)·Q) with σ rising 0→1 as the feeding cell's density passes
    critical by ``band`` veh/km/lane (Zhang & Ioannou 2017, IEEE T-ITS 18(7), ε ≈ 0.15)."""
    sigma = jnp.clip((density_up - critical_up) / band, 0.0, 1.0)
    return jnp.minimum(supply, (1.0 - epsilon * sigma) * capacity)


def gap_acceptance_capacity(major_vph, critical_gap_s, follow_up_s, min_headway_s, model):
    """Minor-stream capacity (veh/h) against a major stream of ``major_vph`` in the merge lane.

    Harders/Drew: q_m = q_p·e^{−q_p·t_c} / (1 − e^{−q_p·t_f});
    Tanner (1962): q_m = q_p·(1 − Δ·q_p)·e^{−q_p·(t_c − Δ)} / (1 − e^{−q_p·t_f})
    (Troutbeck & Brilon 1996, FHWA monograph ch. 8). q_p in veh/s; q_m → 1/t_f as q_p → 0.
    """
    qp = jnp.maximum(major_vph / 3600.0, 1e-6)
    denominator = -jnp.expm1(-qp * follow_up_s)
    if model == "tanner":
        numerator = qp * jnp.clip(1.0 - min_headway_s * qp, 0.0) * jnp.exp(-qp * (critical_gap_s - min_headway_s))
    else:
        numerator = qp * jnp.exp(-qp * critical_gap_s)
    return 3600.0 * numerator / denominator
