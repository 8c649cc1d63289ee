"""Seed-to-seed variation of the CTM's supply side: a stochastic CTM keyed by the episode key.

A microsimulation's discharge rate differs from seed to seed (driver mix, headways drawn per
vehicle), so the study's VEHARR varies by ± 19 vehicles over 5 Vissim seeds; a deterministic
CTM discharges its bottleneck at a fixed capacity whatever the seed. Following the stochastic
CTM of Sumalee et al. (2011, TR-B 45(3), "Stochastic cell transmission model (SCTM)"), whose
sending and receiving functions have random capacity and jam density, each episode draws

- per link l a factor f_l = exp(σ_Q·z_l − σ_Q²/2), z_l ~ N(0, 1) (mean 1, relative std ≈ σ_Q),
  that scales the flow axis of the link's triangular FD: capacity f·Q and jam density f·ρ_J,
  with v_f and w unchanged (so the triangle keeps its shape and the CFL condition holds);
- one capacity-drop size ε' = min(ε·exp(σ_ε·z − σ_ε²/2), 0.9) for the episode.

The draws are made once per episode from the episode's key (``fold_in(key, SPREAD_STREAM)``,
a stream of its own, so the demand draws do not change when the spread is switched on) and
stay fixed over the episode. ``stochastic_capacity.enabled: false`` (the default) skips
everything at trace time: the deterministic CTM, bit for bit.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from trafficjax.network import Network

SPREAD_STREAM = 0x5EED  # fold_in tag: the spread's own random stream


def episode_factors(net: Network, key: jax.Array):
    """(capacity factor (C, *B), capacity-drop ε (*B)) for the episodes of ``key`` (*B keys), or
    ``(None, None)`` when the scenario's stochastic capacity is off."""
    if not net.sim.stochastic_capacity:
        return None, None
    n_links = len(net.topo.link_ids)

    def draw(k):  # one episode: (L,) link factors and the drop size
        z_link, z_drop = jnp.split(jax.random.normal(jax.random.fold_in(k, SPREAD_STREAM), (n_links + 1,)), [n_links])
        f = jnp.exp(net.capacity_cv * z_link - 0.5 * net.capacity_cv**2)
        eps = net.drop_epsilon * jnp.exp(net.drop_cv * z_drop[0] - 0.5 * net.drop_cv**2)
        return f, jnp.minimum(eps, 0.9)

    for _ in key.shape:  # batch axes last, as the batch-last rollout keeps them
        draw = jax.vmap(draw, out_axes=-1)
    link_factor, drop = draw(key)
    cell_link = np.asarray(net.topo.cell_link, np.uint32)
    return link_factor[cell_link], drop
