"""One ``simulate`` batch across N processes (on one host or several) with ``jax.distributed``.

Process i runs shard i of the batch (``simulate(..., shard=(i, N))``: its episodes keep the keys
they have in the whole batch), then an all-gather across the processes (Gloo on CPU) gives every
process the measures of all episodes, equal to one process running ``simulate(seeds=B)``.
Each process uses one JAX CPU device, so run one process per core. No Ray needed::

    # on each of N processes (i = 0 … N-1), the coordinator being process 0's host:
    python -m trafficjax.sweep.distributed mainz_a60 --seeds 4096 \\
        --coordinator 10.0.0.1:7777 --processes N --process-id i --json out.json
"""

from __future__ import annotations

import argparse
import contextlib
import sys

import numpy as np

from trafficjax.fileio import write_json
from trafficjax.simulate import SimulationResult, shard_episodes, simulate


def gathered(mine: SimulationResult, seeds: int, processes: int) -> SimulationResult:
    """Every process's shard of per-episode measures concatenated in episode order, on every
    process (shards are padded to one size for the all-gather)."""
    from jax.experimental import multihost_utils

    names = sorted(mine.measures)
    width = -(-seeds // processes)
    padded = np.full((len(names), width), np.nan, np.float32)
    for row, name in enumerate(names):
        padded[row, : mine.measures[name].size] = mine.measures[name]
    everyone = np.asarray(multihost_utils.process_allgather(padded))  # (processes, measures, width)
    sizes = [hi - lo for lo, hi in (shard_episodes(seeds, i, processes) for i in range(processes))]
    measures = {
        name: np.concatenate([everyone[i, row, :n] for i, n in enumerate(sizes)]) for row, name in enumerate(names)
    }
    return SimulationResult(mine.scenario, mine.model, mine.controller, mine.demand, seeds, measures)


@contextlib.contextmanager
def distributed(coordinator: str, processes: int, process_id: int):
    """``jax.distributed`` over ``processes`` processes, one CPU device each, for the block.
    Enter before JAX computes anything; the coordinator (process 0) listens on ``coordinator``."""
    import jax

    jax.config.update("jax_num_cpu_devices", 1)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(
        coordinator_address=coordinator,
        num_processes=processes,
        process_id=process_id,
        coordinator_bind_address=coordinator,
    )
    try:
        yield
    finally:
        jax.distributed.shutdown()


def simulate_distributed(
    scenario, *, coordinator: str, processes: int, process_id: int, seeds: int = 5, **options
) -> SimulationResult:
    """``simulate(scenario, seeds=seeds, **options)`` split over the processes: each runs its
    shard, and every one returns the whole batch's measures."""
    with distributed(coordinator, processes, process_id):
        return gathered(simulate(scenario, seeds=seeds, shard=(process_id, processes), **options), seeds, processes)


def main(argv: list[str] | None = None) -> int:
    from trafficjax.commands.simulate import add_parser, simulate_options

    parser = argparse.ArgumentParser(prog="python -m trafficjax.sweep.distributed")
    p = add_parser(parser.add_subparsers())
    p.add_argument("--coordinator", required=True, help="HOST:PORT of process 0 (e.g. 127.0.0.1:7777)")
    p.add_argument("--processes", type=int, required=True, help="number of processes N")
    p.add_argument("--process-id", type=int, required=True, help="this process's index, 0 … N-1")
    args = parser.parse_args(["simulate", *(sys.argv[1:] if argv is None else argv)])
    with distributed(args.coordinator, args.processes, args.process_id):
        mine = simulate_options(args, shard=(args.process_id, args.processes))
        result = gathered(mine, args.seeds, args.processes)
    if args.process_id == 0:
        print(result.table())
    if args.json:
        write_json(args.json, result.to_json(), indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
