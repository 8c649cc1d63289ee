"""CTM engine speed on mainz_a60 (no control): episodes/s and cell-updates/s against a bare kernel.

    python benchmarks/bench_ctm.py                      # batches 1, 64, 1024, 4096; writes results/ctm.json
    python benchmarks/bench_ctm.py --batches 1024 --rounds 3
    python benchmarks/bench_ctm.py --quick              # tiny sizes (the smoke test's setting)

Every item runs in its own process (peak RSS is that item's own), items alternate order between
rounds, and each item reports the median over all its timed calls. Items:

- ``engine``: ``trafficjax.engine.rollout.batched_rollout`` (batch-last chunks, one host device);
- ``engine-vmap``: the same rollout vmapped over episodes (the path of models without
  ``batch_last``), for the layout comparison;
- ``engine-2dev``: the same rollout in a process with two host devices
  (``XLA_FLAGS=--xla_force_host_platform_device_count=2``): ``batched_rollout`` splits the
  batch over them with ``shard_map``;
- ``bare``: ``common.bare_kernel`` on a (cells, batch) array for the same number of steps;
- ``spread-on`` / ``spread-off``: the ``engine`` rollout with the stochastic capacities of
  ``trafficjax.ctm.stochastic`` forced on (σ_Q 0.02, σ_ε 0.1) or off, for their cost
  (``--items spread-on spread-off``).
- ``classes-2``: the ``engine`` rollout on the scenario with two vehicle classes added
  (``TWO_CLASSES``: cars 91 %, HGVs 9 % at 20 km/h and PCE 2; the multi-class CTM,
  docs/multiclass.md), against ``engine`` for its cost (``--items engine classes-2``);
  ``--baseline-tree DIR`` also times ``engine`` (and ``classes-2`` when asked for) from another
  checkout (e.g. the commit before a change) in alternating processes, as ``engine@baseline``
  (``classes-2@baseline``, whose ratio is to ``engine@baseline``), for before/after:

      python benchmarks/bench_ctm.py --items engine classes-2 --batches 1024 --rounds 3 \
          --baseline-tree /tmp/main --out benchmarks/results/ctm_classes.json

- ``second-2``: the ``engine`` rollout (one class) with a rider class that has its own
  vehicles, flows and per-cell measure sums and shares everything else (``_second_class_rider``):
  a lower bound on what a second class costs (``classes-2`` over ``engine``) whatever the
  multi-class model, as it leaves out the mixture;

  ``--chunk-cell-episodes N`` sets the rollout's chunk size (cells × classes × episodes) for
  every item; each row records the episodes per chunk it ran (``chunk_episodes``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import common  # noqa: E402

SCENARIO = "mainz_a60"  # the default; --scenario another (e.g. mainz_a60_estimated, the pre-calibration corridor)
ITEMS = ("engine", "bare", "engine-2dev", "engine-vmap", "spread-on", "spread-off", "classes-2", "second-2")
# The two classes of the study's corridor (design.md): cars, and ~9 % HGVs at 15-25 km/h taking two car spaces.
TWO_CLASSES = [
    {"id": "car", "pce": 1.0, "length_m": 4.5, "share": 0.91},
    {"id": "hgv", "pce": 2.0, "length_m": 15.0, "desired_speed_kmh": 20.0, "share": 0.09},
]
DEFAULT_ITEMS = ITEMS[:4]


def _rollout(item: str, horizon_s: float):
    """The jitted rollout to time for an engine item (``batched_rollout`` splits the batch over
    the process's devices itself)."""
    from trafficjax.control.basic import no_control
    from trafficjax.ctm import CTM
    from trafficjax.engine.rollout import batched_rollout

    model = CTM._replace(batch_last=False) if item == "engine-vmap" else CTM
    return batched_rollout(model, no_control(), horizon_s)


def _second_class_rider() -> None:
    """Make this process's rollouts carry a rider class along the one class (the ``second-2``
    item): what a second class needs of its own when everything it shares with the first is free
    (no mixture, no held speed, no split). Each step the rider's vehicles (C, *B) send a tenth of
    the cell's outflow (at most what they hold), receive their upstream cell's rider outflow (a
    gather on the cell axis; a tenth of the inflow where a cell has no upstream cell), move at
    their space-mean speed, and add the six terms of ``metrics._cell_terms`` to six more (C, *B)
    sums, as ``metrics.CellSums.add`` does for each class; ``fold`` reduces the sums over cells
    into the episode's VHT times 0 (XLA keeps a float product by 0, so the work stays in the
    program). The rider rides in ``CellSums``, so its vehicles restart from zero each control
    interval: the cost, not the values, is what the item measures."""
    import jax.numpy as jnp
    import numpy as np

    from trafficjax import metrics
    from trafficjax.batching import trailing

    zeros, add, fold = metrics.CellSums.zeros.__func__, metrics.CellSums.add, metrics.fold
    names = metrics._SUMMED

    def zeros_with_rider(cls, net, batch=()):
        rider = {name: jnp.zeros((net.topo.n_cells, *batch), jnp.float32) for name in (*names, "vehicles")}
        return zeros(cls, net, batch).replace(classes=rider)

    def add_with_rider(self, net, state, flows, arrivals_veh, arrival_share=None):
        out = add(self.replace(classes=None), net, state, flows, arrivals_veh, arrival_share)
        n_batch = jnp.ndim(state.vehicles) - 1
        up = net.topo.upstream_cell
        has_up = trailing(up >= 0, n_batch)
        vehicles = self.classes["vehicles"]
        sent = jnp.minimum(0.1 * flows.outflow_veh, jnp.maximum(vehicles, 0.0))
        received = jnp.where(has_up, sent[np.maximum(up, 0).astype(np.uint32)], 0.1 * flows.inflow_veh)
        occupied = vehicles > 1e-6
        length_per_h = trailing(net.length_km, n_batch) * (3600.0 / net.sim.dt_s)
        speed = jnp.where(occupied, sent * length_per_h / jnp.where(occupied, vehicles, 1.0), flows.speed_kmh)
        speed = jnp.minimum(speed, flows.desired_speed_kmh)
        terms = metrics._cell_terms(net, vehicles, speed, flows.desired_speed_kmh, received)
        rider = {name: self.classes[name] + terms[name] for name in names}
        return out.replace(classes={**rider, "vehicles": vehicles + received - sent})

    def fold_with_rider(net, acc, sums):
        folded = fold(net, acc, sums.replace(classes=None))
        rider = sum(x.sum(axis=0) for x in sums.classes.values())
        return folded.replace(vht=folded.vht + 0.0 * rider)

    metrics.CellSums.zeros = classmethod(zeros_with_rider)
    metrics.CellSums.add = add_with_rider
    metrics.fold = fold_with_rider


def worker(
    item: str, batch: int, horizon_s: float, reps: int, scenario_name: str = SCENARIO, chunk_cell_episodes=None
) -> dict:
    """Time one item in this process (called through ``common.run_worker``); ``chunk_cell_episodes``
    replaces ``engine.rollout.CHUNK_CELL_EPISODES`` (the cells × classes × episodes of a chunk)."""
    import jax
    import numpy as np

    from trafficjax.engine import rollout
    from trafficjax.engine.rollout import chunk_episodes, compiler_options, n_steps, seed_keys
    from trafficjax.scenario import load_scenario

    if chunk_cell_episodes is not None:
        rollout.CHUNK_CELL_EPISODES = chunk_cell_episodes

    devices = 2 if item == "engine-2dev" else 1
    if jax.local_device_count() != devices:
        raise RuntimeError(f"{item} needs {devices} devices, found {jax.local_device_count()}")
    if item == "second-2":
        _second_class_rider()
    if item == "classes-2":
        from trafficjax.scenario.load import parse_scenario, read_scenario_data

        data, source = read_scenario_data(scenario_name)
        scenario = parse_scenario({**data, "vehicle_classes": TWO_CLASSES}, source)
    else:
        scenario = load_scenario(scenario_name)
    net, demand = scenario.network, scenario.demand()
    if item.startswith("spread-"):
        import dataclasses

        on = item == "spread-on"
        net = net.replace(sim=dataclasses.replace(net.sim, stochastic_capacity=on), capacity_cv=0.02, drop_cv=0.1)
    cells, steps = net.topo.n_cells, n_steps(net, horizon_s)
    if item == "bare":
        fn, args = common.bare_kernel(cells, batch, steps)
        timing = common.time_jitted(fn, *args, reps=reps)
        measures = {}
    else:
        fn, keys = _rollout(item, horizon_s), seed_keys(0, batch)
        timing = common.time_jitted(fn, net, demand, keys, reps=reps, compiler_options=compiler_options())
        out = timing["output"].measures
        measures = {name: float(np.mean(out[name])) for name in ("VEHARR", "TTS")}
    del timing["output"]
    return {
        "item": item,
        "batch": batch,
        "devices": devices,
        "cells": cells,
        "steps": steps,
        "horizon_s": horizon_s,
        "chunk_episodes": chunk_episodes(cells * net.topo.n_classes, batch),
        "measures_mean": measures,
        **timing,
    }


def _merge(runs: list[dict]) -> dict:
    """One row from an item's runs (one per round): medians over all timed calls."""
    import statistics

    first = runs[0]
    times = [t for r in runs for t in r["times_s"]]
    cpu = [t for r in runs for t in r["cpu_s"]]
    median = statistics.median(times)
    cell_updates = first["batch"] * first["cells"] * first["steps"]
    return {
        **{k: first[k] for k in ("item", "batch", "devices", "cells", "steps", "horizon_s", "measures_mean")},
        "chunk_episodes": first.get("chunk_episodes"),
        "median_s": median,
        "times_s": times,
        "cpu_s": cpu,
        "median_cpu_s": statistics.median(cpu),
        "episodes_per_s": first["batch"] / median,
        "episodes_per_cpu_s": first["batch"] / statistics.median(cpu),
        "cell_updates_per_s": cell_updates / median,
        "compile_s": statistics.median(r["compile_s"] for r in runs),
        "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
        "xla_bytes": first["xla_bytes"],
        "load_average": [r["load_average"] for r in runs],
    }


BASELINE = "@baseline"  # suffix of an item timed from --baseline-tree


def run_all(
    batches,
    items,
    rounds: int,
    reps: int,
    horizon_s: float,
    scenario: str = SCENARIO,
    baseline_tree=None,
    chunk_cell_episodes=None,
) -> list[dict]:
    plan = [(item, b) for b in batches for item in items if not (item == "engine-2dev" and b % 2)]
    if baseline_tree is not None:  # engine, and classes-2 where asked for, from the other checkout too
        plan += [
            (item + BASELINE, b)
            for item in ("engine", "classes-2")
            if item in items or item == "engine"
            for b in batches
        ]
    runs: dict[tuple[str, int], list[dict]] = {key: [] for key in plan}
    script = Path(__file__).resolve()
    for r in range(rounds):
        for item, b in plan if r % 2 == 0 else plan[::-1]:  # alternate the order between rounds
            env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"} if item == "engine-2dev" else {}
            worker_item, worker_script = item, script
            if item.endswith(BASELINE):  # the same item from the other checkout, with its own package
                worker_item = item.removesuffix(BASELINE)
                worker_script = Path(baseline_tree).resolve() / "benchmarks" / "bench_ctm.py"
                env = {**env, "PYTHONPATH": str(Path(baseline_tree).resolve())}
            args = ["--worker", worker_item, "--batches", str(b), "--horizon", str(horizon_s), "--reps", str(reps)]
            args += ["--scenario", scenario]
            if chunk_cell_episodes is not None and not item.endswith(BASELINE):
                args += ["--chunk-cell-episodes", str(chunk_cell_episodes)]
            result = common.run_worker(worker_script, args, env=env)
            result["item"] = item
            runs[(item, b)].append(result)
            print(f"  round {r + 1}: {item:12s} B={b:<5d} {b / result['median_s']:10.1f} episodes/s", flush=True)
    rows = [_merge(runs[key]) for key in plan]
    bare = {row["batch"]: row for row in rows if row["item"] == "bare"}
    for row in rows:
        if row["batch"] in bare:
            row["ratio_to_bare"] = row["cell_updates_per_s"] / bare[row["batch"]]["cell_updates_per_s"]
    return rows


def table(rows: list[dict]) -> str:
    """Markdown table, one line per batch size."""
    by = {(r["item"], r["batch"]): r for r in rows}
    batches = sorted({r["batch"] for r in rows})
    headers = [
        "batch",
        "episodes/s",
        "episodes per CPU-s",
        "cell-updates/s",
        "compile (s)",
        "peak RSS (MiB)",
        "bare kernel cell-updates/s",
        "engine / bare",
        "2 devices: episodes/s",
        "vmap layout: episodes/s",
    ]
    out = []
    for b in batches:
        e, bare = by.get(("engine", b)), by.get(("bare", b))
        two, vmap = by.get(("engine-2dev", b)), by.get(("engine-vmap", b))

        def fmt(row, key, spec):
            return format(row[key], spec) if row and key in row else "–"

        out.append(
            [
                b,
                fmt(e, "episodes_per_s", ",.0f"),
                fmt(e, "episodes_per_cpu_s", ",.0f"),
                fmt(e, "cell_updates_per_s", ".3g"),
                fmt(e, "compile_s", ".1f"),
                fmt(e, "peak_rss_mb", ",.0f"),
                fmt(bare, "cell_updates_per_s", ".3g"),
                f"{e['ratio_to_bare']:.1%}" if e and "ratio_to_bare" in e else "–",
                fmt(two, "episodes_per_s", ",.0f"),
                fmt(vmap, "episodes_per_s", ",.0f"),
            ]
        )
    return common.markdown_table(headers, out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--items", nargs="+", choices=ITEMS, default=list(DEFAULT_ITEMS))
    parser.add_argument("--rounds", type=int, default=2, help="processes per item, in alternating order")
    parser.add_argument("--reps", type=int, default=5, help="timed calls per process (at least)")
    parser.add_argument("--horizon", type=float, default=2500.0, help="episode length (s)")
    parser.add_argument("--scenario", default=SCENARIO, help="a built-in scenario or a scenario file")
    parser.add_argument("--out", type=Path, default=common.RESULTS_DIR / "ctm.json")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: 120 s, 1 round, batches 1 and 8 unless given")
    parser.add_argument("--baseline-tree", type=Path, default=None, help="also time 'engine' from this checkout")
    parser.add_argument(
        "--chunk-cell-episodes",
        type=int,
        default=None,
        help="cells × classes × episodes per chunk of the batch-last rollout (default: the engine's, 2**15)",
    )
    parser.add_argument("--worker", choices=ITEMS, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        common.emit(
            worker(args.worker, args.batches[0], args.horizon, args.reps, args.scenario, args.chunk_cell_episodes)
        )
        return 0
    if args.quick:
        args.batches = [1, 8] if args.batches == parser.get_default("batches") else args.batches
        args.horizon, args.rounds, args.reps = 120.0, 1, 2
    machine = common.machine_info()
    print(f"{args.scenario}, {args.horizon:g} s, no control · {machine['cpu']} · {machine['cores']} cores", flush=True)
    if args.chunk_cell_episodes is not None and args.baseline_tree is not None:
        parser.error("--chunk-cell-episodes applies to this checkout only: drop --baseline-tree")
    rows = run_all(
        args.batches,
        args.items,
        args.rounds,
        args.reps,
        args.horizon,
        args.scenario,
        args.baseline_tree,
        args.chunk_cell_episodes,
    )
    payload = {
        "benchmark": "ctm",
        "scenario": args.scenario,
        "command": "python benchmarks/bench_ctm.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": machine,
        "cpus_usable": len(os.sched_getaffinity(0)),  # e.g. 1 under ``taskset -c 0``
        "load_average_end": common.load_average(),
        "rows": rows,
    }
    common.write_json(args.out, payload)
    print(table(rows))
    by = {(r["item"], r["batch"]): r for r in rows}
    for r in rows:
        compared = ("classes-2", "second-2", "engine" + BASELINE, "classes-2" + BASELINE)
        if r["item"] in compared and ("engine", r["batch"]) in by:
            base = by[("engine" + BASELINE if r["item"] == "classes-2" + BASELINE else "engine", r["batch"])]
            ratio, cpu = r["median_s"] / base["median_s"], r["median_cpu_s"] / base["median_cpu_s"]
            ms = r["median_s"] * 1e3
            print(f"{r['item']:16s} B={r['batch']:<5d} {ms:9.1f} ms, {ratio:.3f} × engine ({cpu:.3f} × in CPU time)")
        if r["item"].startswith("spread-"):
            rate, per_cpu = r["episodes_per_s"], r["episodes_per_cpu_s"]
            print(f"{r['item']:10s} B={r['batch']:<5d} {rate:10.1f} episodes/s, {per_cpu:10.1f} episodes per CPU-s")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
