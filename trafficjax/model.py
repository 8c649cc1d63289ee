"""The interface every traffic model implements (CTM, METANET): init_state and step."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
from flax import struct


@struct.dataclass
class StepInputs:
    """What drives one model step besides the state."""

    speed_limit_kmh: jax.Array  # (C,) limit per cell (inf = none), before compliance blending
    green: jax.Array  # (R,) ramp-signal green share this step, in [0, 1]
    arrivals_veh: jax.Array  # (O,) vehicles joining each origin queue this step
    # The episode's stochastic supply (``ctm.stochastic``), None when off; the CTM reads them.
    capacity_factor: jax.Array | None = None  # (C,) scales each cell's capacity and jam density
    drop_epsilon: jax.Array | None = None  # () the episode's capacity-drop size


@struct.dataclass
class StepFlows:
    """What happened in one step, in vehicles per step unless noted."""

    inflow_veh: jax.Array  # (C,) vehicles entering each cell
    outflow_veh: jax.Array  # (C,) vehicles leaving each cell
    entered_veh: jax.Array  # (O,) vehicles leaving origin queues into the network
    exited_veh: jax.Array  # (D,) vehicles reaching destinations
    speed_kmh: jax.Array  # (C,) space-mean speed in each cell during the step
    desired_speed_kmh: jax.Array  # (C,) speed in force: the compliance-blended limit, at most the free speed


class Model(NamedTuple):
    """A traffic model: ``init_state(net) -> state``; ``step(net, state, inputs) -> (state, flows)``.

    ``build_network(scenario) -> Network`` compiles the scenario for this model (CTM cells,
    METANET segments; model-specific parameters go in ``Network.model_params``). States carry
    at least ``vehicles`` (C,) and ``queue_veh`` (O,), which the metrics read.

    ``batch_last``: ``step`` also accepts states and inputs with trailing batch axes
    (``vehicles`` (C, *B), ``green`` (R, *B), ...), so ``batched_rollout`` keeps the batch as
    the last (fastest-varying) axis instead of vmapping over episodes.
    """

    name: str
    init_state: Callable[..., Any]
    step: Callable[..., tuple[Any, StepFlows]]
    build_network: Callable[..., Any]
    batch_last: bool = False
