"""Shared builders for small scenario mappings (validated with ``parse_scenario`` in the tests).

The reference road: 1 lane, 100 km/h, 1,800 veh/h/lane, jam density 150 veh/km/lane, so the
critical density is 18 veh/km/lane and the wave speed w = 1800 / (150 − 18) ≈ 13.64 km/h.
"""

from __future__ import annotations

import copy
import os

import jax
import pytest

# In-process CLI tests must not write compiled programs into the user's cache directory
# (tests/test_compile_cache.py runs the CLI with its own directory in subprocesses).
os.environ.setdefault("TRAFFICJAX_NO_COMPILE_CACHE", "1")
# Tests compile many small programs and run each briefly: XLA's CPU backend at LLVM optimisation
# level 0 compiles them about a third faster. The HLO passes are the same; results move by float32
# round-off only (tests/test_optimisation_level.py checks the default level against it). The
# command line, the library and the benchmarks keep XLA's default. Subprocesses inherit the flag.
if "--xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_backend_optimization_level=0".strip()
# One JAX CPU device in every test process, whichever test touches JAX first: the in-process CLI
# tests call use_cpu_cores(), which would otherwise give the rest of that worker one device per core
# (tests that need several devices start a subprocess with their own XLA_FLAGS).
jax.devices()

FREE_KMH, CAPACITY_VPHPL, JAM_VPKMPL = 100.0, 1800.0, 150.0

ROAD = {
    "name": "road",
    "simulation": {"time_step_s": 3.6, "cell_length_m": 100, "control_interval_s": 36, "horizon_s": 360},
    "link_defaults": {
        "lanes": 1,
        "free_speed_kmh": FREE_KMH,
        "capacity_vphpl": CAPACITY_VPHPL,
        "jam_density_vpkmpl": JAM_VPKMPL,
    },
    "links": [{"id": "road", "length_m": 1000}],
    "origins": [{"id": "entry", "link": "road"}],
    "destinations": [{"link": "road"}],
    "super_segments": [{"id": "road", "links": ["road"]}],
    "demand": {"default": "base", "patterns": {"base": {"entry": [[0, 900]]}}},
}

MERGE = {
    "name": "merge",
    "simulation": {"time_step_s": 2, "cell_length_m": 100, "control_interval_s": 60, "horizon_s": 600},
    "link_defaults": ROAD["link_defaults"],
    "links": [
        {"id": "main", "length_m": 200},
        {"id": "ramp", "length_m": 200},
        {"id": "down", "length_m": 200},
    ],
    "nodes": [{"from": ["main", "ramp"], "to": ["down"], "priorities": [0.6, 0.4]}],
    "origins": [{"id": "m", "link": "main"}, {"id": "r", "link": "ramp"}],
    "destinations": [{"link": "down"}],
    "merge": {"capacity_drop": {"enabled": False}},
    "demand": {"default": "base", "patterns": {"base": {"m": [[0, 1000]], "r": [[0, 500]]}}},
}


@pytest.fixture
def road() -> dict:
    """A fresh copy of the 1 km single-lane reference road (dt 3.6 s, 100 m cells: CFL number 1)."""
    return copy.deepcopy(ROAD)


@pytest.fixture
def merge() -> dict:
    """A fresh copy of a 2→1 merge of three 200 m single-lane links, priorities 0.6 / 0.4."""
    return copy.deepcopy(MERGE)


@pytest.fixture
def greedy_beats_random():
    """``check(env, greedy)``: mean return of ``greedy(obs)`` over 8 episodes minus that of
    uniformly random actions on the same seeds."""

    def episode_return(env, policy, key):
        obs, state = env.reset(key)

        def decide(carry, k):
            obs, state, total = carry
            obs, state, reward, _, _ = env.step(k, state, policy(obs, k))
            return (obs, state, total + reward), None

        (_, _, total), _ = jax.lax.scan(decide, (obs, state, 0.0), jax.random.split(key, env.n_intervals))
        return total

    def check(env, greedy):
        keys = jax.random.split(jax.random.key(123), 8)
        rand = lambda obs, k: jax.random.randint(k, (env.n_segments,), 0, env.n_actions)  # noqa: E731
        trained = jax.jit(jax.vmap(lambda k: episode_return(env, lambda o, _: greedy(o), k)))(keys).mean()
        random = jax.jit(jax.vmap(lambda k: episode_return(env, rand, k)))(keys).mean()
        return float(trained) - float(random)

    return check
