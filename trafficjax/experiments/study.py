"""The study's Table 1 next to ours: no control, SRC and SRC-TL, each controller's change against
no control, the study's and ours, measure by measure.

The study's numbers come from one data file, ``trafficjax/data/study_table1.yaml`` (Bhardwaj et
al., "Self-Regulating Cars", Table 1; converted to trafficjax's units, with its source).
"""

from __future__ import annotations

import functools
from importlib import resources

import numpy as np
import yaml

from trafficjax.metrics import MEASURES

# Our column label (``compare``'s: trained policies are labelled by regime) -> the study's column.
STUDY_COLUMNS = {"no-control": "no_control", "src": "src", "src-tl": "src_tl"}
STUDY_LABELS = {"no_control": "no control", "src": "SRC", "src_tl": "SRC-TL"}
# Measures whose numbers are not comparable in kind (docs/metrics.md): flagged in the table.
PROXIES = ("STOPSAVG", "STOPSTOT", "DELAYSTOPAVG", "DELAYSTOPTOT", "EMISSIONSCO2")


@functools.cache
def study_table1() -> dict:
    """The data file as a mapping: ``source`` and ``table1[column][measure] = [mean, std]``."""
    text = (resources.files("trafficjax") / "data" / "study_table1.yaml").read_text()
    return yaml.safe_load(text)


def _num(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.4g}"


def _pct(new: float, base: float) -> float:
    return 100.0 * (new - base) / base if base else float("nan")


def side_by_side(values: dict[str, dict[str, np.ndarray]]) -> str:
    """Markdown: per measure the study's and our no-control means, then for SRC and SRC-TL the
    change against no control, study's and ours. ``values[label][measure]`` are our per-seed
    values under ``compare``'s labels; study columns without ours show the study alone."""
    study = study_table1()["table1"]
    ours = {col: values[label] for label, col in STUDY_COLUMNS.items() if label in values}
    controlled = [c for c in ("src", "src_tl") if c in study]
    head = ["measure", "unit", "no control: study", "no control: ours"]
    for c in controlled:
        head += [f"{STUDY_LABELS[c]} vs no control: study", f"{STUDY_LABELS[c]}: ours"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    base = ours.get("no_control", {})
    for m in study["no_control"]:
        if m not in MEASURES:
            continue
        s_base = study["no_control"][m][0]
        ours_base = float(np.mean(base[m])) if m in base else float("nan")
        row = [m + (" (proxy)" if m in PROXIES else ""), MEASURES[m][0], _num(s_base), _num(ours_base)]
        for c in controlled:
            row.append(f"{_pct(study[c][m][0], s_base):+.1f} %")
            if c in ours and m in ours[c] and m in base:
                row.append(f"{_pct(float(np.mean(ours[c][m])), ours_base):+.1f} %")
            else:
                row.append("–")
        lines.append("| " + " | ".join(row) + " |")
    note = (
        f"\nStudy: {study_table1()['source']} (Vissim, 5 seeds); ours: trafficjax, "
        "the same measures (docs/metrics.md). (proxy): a macroscopic stand-in, not comparable in size."
    )
    return "\n".join(lines) + "\n" + note
