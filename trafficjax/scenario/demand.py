"""Compile one named demand pattern of a ``ScenarioSpec`` into ``Demand`` knot arrays."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from trafficjax.errors import ScenarioError
from trafficjax.network import Demand
from trafficjax.scenario.spec import ScenarioSpec


def compile_demand(spec: ScenarioSpec, pattern: str, source: str = "<scenario>") -> Demand:
    """Knot arrays (O, K) for one named pattern; origins it omits get zero demand."""
    patterns = spec.demand.patterns
    if pattern not in patterns:
        raise ScenarioError(
            f"unknown demand pattern {pattern!r}; this scenario has {sorted(patterns)}",
            source=source,
            field="demand.patterns",
        )
    origin_ids = [o.id for o in spec.origins]
    for name, by_origin in patterns.items():
        for oid in by_origin:
            if oid not in origin_ids:
                raise ScenarioError(
                    f"unknown origin {oid!r}; known: {origin_ids}", source=source, field=f"demand.patterns.{name}"
                )
    rows = patterns[pattern]
    width = max([len(rows.get(oid, [])) for oid in origin_ids] + [1])
    t = np.zeros((len(origin_ids), width))
    lo = np.zeros_like(t)
    hi = np.zeros_like(t)
    for i, oid in enumerate(origin_ids):
        knots = rows.get(oid, [(0.0, 0.0)])
        for k in range(width):
            time, value = knots[min(k, len(knots) - 1)]
            low, high = value if isinstance(value, tuple) else (value, value)
            t[i, k], lo[i, k], hi[i, k] = time, low, high
    return Demand(
        time_s=jnp.asarray(t, jnp.float32),
        low_vph=jnp.asarray(lo, jnp.float32),
        high_vph=jnp.asarray(hi, jnp.float32),
        poisson=spec.demand.poisson,
    )
