"""``trafficjax compare SCENARIO``: every controller on the same seeds, as the study's Table 1."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("compare", help="compare controllers on the same seeds (Table 1 layout)")
    p.add_argument("scenario")
    p.add_argument("--model", default="ctm")
    p.add_argument("--controllers", default="all", help="comma-separated names, or 'all' (default)")
    p.add_argument("--policies", default=None, help="directory with trained checkpoints (default: --out)")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--demand", default=None)
    p.add_argument("--horizon", type=float, default=None)
    p.add_argument("--out", type=Path, default=Path("results/compare"))
    return p


def compare_options(args, *, progress=None):
    """The ``Comparison`` this command's options ask for (also a sweep trial's job)."""
    from trafficjax.experiments.compare import compare, find_policies

    return compare(
        args.scenario,
        args.controllers,
        model=args.model,
        seeds=args.seeds,
        demand=args.demand,
        horizon_s=args.horizon,
        policies=find_policies(args.policies, option="--policies") if args.policies else find_policies(args.out),
        progress=progress,
    )


def run(args) -> int:
    from trafficjax.experiments.compare import write_comparison

    comparison = compare_options(args, progress=lambda name: print(f"  {name} …"))
    print(comparison.table.to_markdown())
    paths = write_comparison(comparison, args.out)
    if "study" in paths:
        print("\nthe study's Table 1 beside ours:\n" + Path(paths["study"]).read_text())
    print(f"best by TTS: {paths['best']}; wrote {args.out}")
    return 0
