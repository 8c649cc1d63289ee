"""The study's Table 1 layout: measures as rows (grouped, ↑/↓), controllers as columns.

One ``Table`` holds the numbers; Markdown, CSV and JSON are three renderings of it, so they
always agree. The best mean per row (highest for ↑ rows, lowest for ↓ rows) is marked.
"""

from __future__ import annotations

import csv
import dataclasses
import io

import numpy as np

from trafficjax.fileio import write_json
from trafficjax.metrics import MEASURES

GROUP_ORDER = ("throughput", "flow smoothness", "delay", "congestion", "emissions")
ARROW = {"up": "↑", "down": "↓"}


@dataclasses.dataclass
class Table:
    """Per-seed values ``values[column][measure]`` (arrays over seeds) with display metadata."""

    columns: list[str]
    values: dict[str, dict[str, np.ndarray]]
    title: str = ""

    @property
    def rows(self) -> list[str]:
        """Measures in group order, then in ``MEASURES`` order within a group."""
        present = set.intersection(*(set(v) for v in self.values.values()))
        return [m for g in GROUP_ORDER for m, (_, _, group) in MEASURES.items() if group == g and m in present]

    def mean(self, column: str, measure: str) -> float:
        return float(np.mean(self.values[column][measure]))

    def std(self, column: str, measure: str) -> float:
        return float(np.std(self.values[column][measure]))

    def best(self, measure: str) -> list[str]:
        """Columns holding the best mean of a row (ties all count)."""
        means = np.array([self.mean(c, measure) for c in self.columns])
        target = means.max() if MEASURES[measure][1] == "up" else means.min()
        return [c for c, m in zip(self.columns, means, strict=True) if np.isclose(m, target, rtol=1e-9, atol=1e-12)]

    def to_json(self) -> dict:
        rows = {}
        for m in self.rows:
            unit, direction, group = MEASURES[m]
            rows[m] = {
                "unit": unit,
                "direction": direction,
                "group": group,
                "best": self.best(m),
                "columns": {
                    c: {"mean": self.mean(c, m), "std": self.std(c, m), "values": [float(x) for x in self.values[c][m]]}
                    for c in self.columns
                },
            }
        return {"title": self.title, "columns": self.columns, "measures": rows}

    def to_markdown(self, digits: int = 1) -> str:
        head = ["group", "measure", "unit", ""] + self.columns
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for m in self.rows:
            unit, direction, group = MEASURES[m]
            best = self.best(m)
            cells = []
            for c in self.columns:
                text = f"{self.mean(c, m):.{digits}f} ± {self.std(c, m):.{digits}f}"
                cells.append(f"**{text}**" if c in best else text)
            lines.append("| " + " | ".join([group, m, unit, ARROW[direction], *cells]) + " |")
        return "\n".join(lines)

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow(["group", "measure", "unit", "direction", "column", "mean", "std", "best"])
        for m in self.rows:
            unit, direction, group = MEASURES[m]
            best = self.best(m)
            for c in self.columns:
                writer.writerow([group, m, unit, direction, c, repr(self.mean(c, m)), repr(self.std(c, m)), c in best])
        return buf.getvalue()

    def write(self, out_dir, stem: str) -> dict[str, str]:
        """Write ``stem.md``, ``stem.csv`` and ``stem.json`` into ``out_dir``."""
        from pathlib import Path

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"markdown": out / f"{stem}.md", "csv": out / f"{stem}.csv", "json": out / f"{stem}.json"}
        paths["markdown"].write_text((f"### {self.title}\n\n" if self.title else "") + self.to_markdown() + "\n")
        paths["csv"].write_text(self.to_csv())
        write_json(paths["json"], self.to_json())
        return {k: str(v) for k, v in paths.items()}
