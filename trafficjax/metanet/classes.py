"""Vehicle classes in METANET (Deo, De Schutter & Hegyi 2009, IFAC Proc. 42(15)): class sums,
mixtures and splits over a leading class axis (K, ...), and each class's speeds in force.

Every helper passes the one class through untouched (a static ``K == 1`` branch), so a network
without classes runs exactly the single-class arithmetic: no x·(y/x), no weighted mean of one.
"""

from __future__ import annotations

import jax.numpy as jnp

from trafficjax.batching import class_sum
from trafficjax.ctm.fd import class_free_speed


def effective_density(rho, pce):
    """PCE density ρ̄ = Σ_u p_u·ρ_u (Deo et al. 2009): what every class's speed law and the
    anticipation term see. ``rho`` (K, C, *B), ``pce`` (K, 1, ...) → (C, *B)."""
    return class_sum(pce * rho)


def mix(values, weights):
    """Σ_u w_u·x_u / Σ_u w_u over the class axis; equal weights where Σ w = 0; the one class as is."""
    if values.shape[0] == 1:
        return values[0]
    total = class_sum(weights)
    some = total > 0
    w = jnp.where(some, weights, 1.0)
    return class_sum(w * values) / jnp.where(some, total, float(values.shape[0]))


def split(total_pce, available, pce):
    """Class flows (K, ...) of a PCE flow ``total_pce`` (...) leaving a well-mixed point queue that
    has ``available`` (K, ...) veh/h of each class: each class in proportion to what it has, so
    no class leaves ahead of another (FIFO in the mean). ``total_pce`` ≤ Σ p·available."""
    if available.shape[0] == 1:
        return (total_pce / pce[0])[None]
    pce_available = class_sum(pce * available)
    # at most what each class has: in float32 the ratio can exceed 1 by round-off, and a queue
    # driven below zero would send a negative, growing flow the next step
    return jnp.minimum(available * (total_pce / jnp.maximum(pce_available, 1e-9)), available)


def cap_pce(q, pce, cap):
    """Class flows (K, ...) scaled together so that their PCE sum is at most ``cap`` (...): a signal
    or a destination meters PCE, and every class leaves in proportion to its flow."""
    if q.shape[0] == 1:
        return (jnp.minimum(pce[0] * q[0], cap) / pce[0])[None]
    total = class_sum(pce * q)
    over = total > cap  # cap may be inf (free outflow): divide only where it binds (finite gradients)
    return q * jnp.where(over, cap / jnp.where(over, total, 1.0), 1.0)


def class_speeds(net, limit_kmh, compliance):
    """(in force f_u, base b_u), each (K, C, *B) km/h, under the speed command ``limit_kmh`` (C, *B).

    f_u is ``ctm.fd.class_free_speed`` (the action semantics shared with the CTM). b_u is the
    free speed of the class's speed law V_u(ρ̄) = b_u·exp(−(1/a)(ρ̄/ρ_crit)^a): under ``limit`` its
    own desired speed (zone-capped), so a command only caps it through (1 + α)·f_u (Hegyi 2005);
    under ``desired`` the commanded speed itself, so a command can raise a slow class.
    """
    speed = class_free_speed(net, limit_kmh, compliance)
    if net.sim.speed_action == "desired":
        return speed, speed
    col = lambda x: jnp.reshape(x, jnp.shape(x) + (1,) * (jnp.ndim(limit_kmh) - 1))  # noqa: E731
    topo = net.topo
    base = col(net.class_speed_kmh) if topo.has_classes else col(net.free_speed_kmh)[None]
    if topo.has_speed_zones:
        base = jnp.minimum(base, col(net.zone_speed_kmh))
    return speed, jnp.broadcast_to(base, speed.shape)
