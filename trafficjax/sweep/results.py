"""Trial records and the sweep's results table (``results.csv``, ``results.json``, ``summary.png``).

Each finished trial leaves ``OUT/<trial>/measures.json``, written atomically by the trial
itself; the table is built from those files alone, so it is the same whether the sweep ran in
one go or was killed and resumed.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from trafficjax.errors import ConfigError
from trafficjax.fileio import read_json, write_json
from trafficjax.sweep.spec import Sweep, Trial

RECORD = "measures.json"


def read_trial(out: Path, trial: Trial) -> dict | None:
    """The trial's finished record, or None if it has none (or one for other values)."""
    path = Path(out) / trial.name / RECORD
    if not path.is_file():
        return None
    record = read_json(path)
    return record if record.get("values") == trial.values else None


def write_trial(out: Path, trial: Trial, record: dict) -> Path:
    """The trial's record, atomically: a kill leaves no file or the whole one, never half of one."""
    return write_json(Path(out) / trial.name / RECORD, record)


def table_rows(sweep: Sweep, out: Path) -> tuple[list[dict], list[str]]:
    """One row per finished trial (trial, varied values, ``M_mean``/``M_std`` per measure,
    ``wall_s``) in trial order, and the names of the trials without a record."""
    rows, missing = [], []
    for trial in sweep.trials():
        record = read_trial(out, trial)
        if record is None:
            missing.append(trial.name)
            continue
        row = {"trial": trial.name, **({"case": trial.case} if trial.case else {}), **trial.values}
        for name, stats in record["measures"].items():
            row[f"{name}_mean"], row[f"{name}_std"] = stats["mean"], stats["std"]
        row["wall_s"] = record["wall_s"]
        rows.append(row)
    return rows, missing


def write_table(rows: list[dict], out: Path) -> dict[str, Path]:
    out = Path(out)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with (out / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, columns)  # a case's options are blank in rows of other cases
        writer.writeheader()
        writer.writerows(rows)
    write_json(out / "results.json", rows)
    return {"csv": out / "results.csv", "json": out / "results.json"}


def plot_summary(sweep: Sweep, rows: list[dict], path: Path) -> Path:
    """The metric against each varied value: one panel per varied option, one line per
    combination of the other options; trials that differ only in ``seed`` are pooled (mean,
    with their spread as error bars), otherwise the bars are the trial's own std over seeds."""
    from trafficjax.plots import _pyplot, save_figure

    metric = sweep.spec.metric
    if rows and f"{metric}_mean" not in rows[0]:
        options = sorted(k.removesuffix("_mean") for k in rows[0] if k.endswith("_mean"))
        raise ConfigError(f"{sweep.source}: metric {metric!r} is not a measure of this job; measures: {options}")
    plt = _pyplot()
    panels = [k for k in sweep.varied if k != "seed"] or sweep.varied
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6), constrained_layout=True, squeeze=False)
    for ax, key in zip(axes[0], panels, strict=True):
        others = [k for k in panels if k != key]
        lines: dict[tuple, dict] = {}
        for row in rows:
            line = lines.setdefault(tuple(row.get(k) for k in others), {})
            line.setdefault(row.get(key), []).append((row[f"{metric}_mean"], row[f"{metric}_std"]))
        for label, points in lines.items():
            xs = list(points)
            ys = [float(np.mean([m for m, _ in points[x]])) for x in xs]
            errs = [_spread(points[x]) for x in xs]
            name = ", ".join(f"{k}={v}" for k, v in zip(others, label, strict=True)) or None
            positions = xs if all(isinstance(x, (int, float)) for x in xs) else range(len(xs))
            ax.errorbar(positions, ys, yerr=errs, marker="o", capsize=3, label=name)
            if positions is not xs:
                ax.set_xticks(list(positions), [str(x) for x in xs], rotation=20)
        ax.set(xlabel=key, ylabel=metric, title=f"{sweep.spec.name}: {metric} by {key}")
        if len(lines) > 1:
            ax.legend(fontsize=7)
    return save_figure(fig, path)


def _spread(points: list[tuple[float, float | None]]) -> float:
    if len(points) > 1:
        return float(np.std([m for m, _ in points]))
    std = points[0][1]
    return 0.0 if std is None or math.isnan(std) else float(std)
