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


def write_comparison(comparison, out: Path) -> dict:
    """Table (md/csv/json), relative-change figure, space-time diagrams of no control and the best."""
    from trafficjax.experiments.compare import plot_relative
    from trafficjax.plots import space_time_density
    from trafficjax.scenario.load import load_scenario
    from trafficjax.simulate import get_model, simulate

    paths = comparison.table.write(out, "table1")
    paths["relative"] = str(plot_relative(comparison, out / "relative_change.png"))
    best = comparison.best("TTS")
    sc_name, model = comparison.scenario, comparison.model
    net = get_model(model).build_network(load_scenario(sc_name))
    runs = {}
    for stem, label in (("spacetime_no_control", "no-control"), ("spacetime_best", best)):
        if label not in runs:
            spec = comparison.results[label].controller
            runs[label] = simulate(
                sc_name,
                model=model,
                controller=spec,
                seeds=1,
                demand=comparison.demand,
                horizon_s=comparison.horizon_s,
                record=True,
            )
        paths[stem] = str(
            space_time_density(net, runs[label].trajectory, out / f"{stem}.png", title=f"{sc_name} · {label}")
        )
    paths["best"] = best
    return paths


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
        policies=find_policies(args.policies or args.out),
        progress=progress,
    )


def run(args) -> int:
    comparison = compare_options(args, progress=lambda name: print(f"  {name} …"))
    print(comparison.table.to_markdown())
    paths = write_comparison(comparison, args.out)
    print(f"best by TTS: {paths['best']}; wrote {args.out}")
    return 0
