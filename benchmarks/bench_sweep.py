"""Sweep cost on Ray Tune: concurrent vs sequential trials, Ray start and per-trial overhead.

    python benchmarks/bench_sweep.py                  # 4 trials, 2 rounds; writes results/sweep.json
    python benchmarks/bench_sweep.py --rounds 1 --seeds 64

Needs the ``ray`` extra. Each round runs, in alternating order, the same 4 single-CPU
``simulate`` trials (mainz_a60, one controller each) as a sweep with 2 trials at once and as a
sweep with one at a time, plus the same 4 runs as plain ``trafficjax simulate`` processes one
after another (one JAX device each, held to one core as a trial is). The compilation cache is
off, so every trial compiles.

- speed-up: sequential sweep wall / concurrent sweep wall (trials only, Ray start excluded);
- Ray start: ``ray.init`` of the private local instance;
- per-trial overhead: (sequential sweep wall − the same 4 plain processes' wall) / 4 — what a
  Tune trial adds to running its command line, process start and imports being paid by both.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import common  # noqa: E402

CONTROLLERS = ("no-control", "fixed-speed:60", "fixed-speed:45", "mtfc")


def sweep_spec(seeds: int, concurrent: int, pin: bool) -> dict:
    return {
        "name": f"bench-{concurrent}",
        "job": "simulate",
        "args": {"scenario": "mainz_a60", "seeds": seeds},
        "search": {"grid": {"controller": list(CONTROLLERS)}},
        "trial": {"cpus": 1, "max_concurrent": concurrent, "pin_cores": pin},
    }


def time_sweep(seeds: int, concurrent: int, pin: bool, workdir: Path) -> dict:
    from trafficjax.sweep import parse_sweep, run_sweep

    load = common.load_average()
    sweep = parse_sweep(sweep_spec(seeds, concurrent, pin))
    done = run_sweep(sweep, workdir / f"sweep-{concurrent}-{time.time_ns()}")
    if done["failed"]:
        raise RuntimeError(f"trials failed: {done['failed']}")
    jobs = [row["wall_s"] for row in done["rows"]]
    return {"ray_start_s": done["ray_start_s"], "fit_s": done["fit_s"], "job_s": jobs, "load_average": load}


def time_plain(seeds: int, pin: bool) -> dict:
    """The 4 trials as ``trafficjax simulate`` processes, one after another, one device each
    (and held to one core, as a pinned trial is, with ``pin``)."""
    load = common.load_average()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "XLA_FLAGS": "--xla_force_host_platform_device_count=1"}
    start = time.perf_counter()
    for controller in CONTROLLERS:
        cmd = [sys.executable, "-m", "trafficjax.cli", "simulate", "mainz_a60", "--seeds", str(seeds)]
        subprocess.run(
            [*cmd, "--controller", controller],
            env=env,
            check=True,
            capture_output=True,
            preexec_fn=(lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})) if pin else None,
        )
    return {"wall_s": time.perf_counter() - start, "load_average": load}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=256, help="episodes per trial (default: 256)")
    parser.add_argument("--no-pin", action="store_true", help="trials not held to their cores (pin_cores: false)")
    parser.add_argument("--out", type=Path, default=common.RESULTS_DIR / "sweep.json")
    args = parser.parse_args()
    os.environ["TRAFFICJAX_NO_COMPILE_CACHE"] = "1"
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            order = (2, 1) if r % 2 == 0 else (1, 2)
            entry = {str(c): time_sweep(args.seeds, c, not args.no_pin, Path(tmp)) for c in order}
            entry["plain"] = time_plain(args.seeds, not args.no_pin)
            rounds.append(entry)
            print(
                f"round {r}: concurrent {entry['2']['fit_s']:.1f} s, sequential {entry['1']['fit_s']:.1f} s, "
                f"plain {entry['plain']['wall_s']:.1f} s",
                flush=True,
            )
    med = statistics.median
    speedups = [e["1"]["fit_s"] / e["2"]["fit_s"] for e in rounds]
    overhead = [(e["1"]["fit_s"] - e["plain"]["wall_s"]) / len(CONTROLLERS) for e in rounds]
    starts = [e[c]["ray_start_s"] for e in rounds for c in ("1", "2")]
    summary = {
        "speedup_2_concurrent": med(speedups),
        "ray_start_s": med(starts),
        "per_trial_overhead_s": med(overhead),
        "speedups": speedups,
        "per_trial_overheads_s": overhead,
    }
    common.write_json(
        args.out,
        {
            "machine": common.machine_info(),
            "seeds": args.seeds,
            "pin_cores": not args.no_pin,
            "rounds": rounds,
            "summary": summary,
        },
    )
    rows = [
        ["4 trials, 2 at once (s)", f"{med(e['2']['fit_s'] for e in rounds):.1f}"],
        ["4 trials, 1 at a time (s)", f"{med(e['1']['fit_s'] for e in rounds):.1f}"],
        ["4 plain processes (s)", f"{med(e['plain']['wall_s'] for e in rounds):.1f}"],
        ["speed-up", f"{summary['speedup_2_concurrent']:.2f}×"],
        ["Ray start (s)", f"{summary['ray_start_s']:.1f}"],
        ["per-trial overhead (s)", f"{summary['per_trial_overhead_s']:.2f}"],
    ]
    print(common.markdown_table(["", "median"], rows))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
