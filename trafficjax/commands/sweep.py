"""``trafficjax sweep SWEEP.yaml --out DIR``: one Ray Tune trial per combination (docs/sweeps.md)."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("sweep", help="run a sweep file on Ray Tune (needs the 'ray' extra)")
    p.add_argument("sweep", type=Path, help="sweep file (.yaml), e.g. examples/sweeps/smoke.yaml")
    p.add_argument("--out", type=Path, required=True, help="output folder: DIR/<trial>/, results.csv/.json")
    p.add_argument("--address", default=None, help="join this Ray cluster (default: a private local instance)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out without redoing finished trials")
    return p


def run(args) -> int:
    import sys
    import warnings

    from trafficjax.sweep.runner import run_sweep
    from trafficjax.sweep.spec import load_sweep

    # Ray starts its servers with fork + exec, which JAX's fork warning cannot tell from a bare fork.
    warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
    sweep = load_sweep(args.sweep)
    n = len(sweep.trials())
    print(f"sweep {sweep.spec.name}: {n} {sweep.spec.job} trials, {sweep.spec.trial.cpus} CPU each → {args.out}")
    done = run_sweep(sweep, args.out, address=args.address, resume=args.resume)
    print(f"Ray start {done['ray_start_s']:.1f} s, trials {done['fit_s']:.1f} s")
    for path in done["paths"].values():
        print(f"wrote {path}")
    if done["failed"]:
        print(f"trafficjax sweep: {len(done['failed'])} trials failed: {', '.join(done['failed'])}", file=sys.stderr)
        return 1
    return 0
