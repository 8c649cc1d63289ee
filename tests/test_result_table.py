"""``SimulationResult.table()``: one aligned column of values whatever the measure names' lengths."""

import numpy as np

from trafficjax.metrics import MEASURES
from trafficjax.simulate import SimulationResult


def test_values_line_up_under_the_longest_measure_name():
    assert max(map(len, MEASURES)) > 14  # DELAYAVG_FREESPEED and others: longer than the old fixed column
    measures = {name: np.array([1.0, 3.0]) * (i + 1) for i, name in enumerate(MEASURES)}
    result = SimulationResult("road", "ctm", "no-control", "high", 2, measures)
    rows = result.table().splitlines()[2:]
    assert [row.split()[0] for row in rows] == list(MEASURES)
    assert len({row.index("±") for row in rows}) == 1  # one column for every row
    width = max(map(len, MEASURES))
    for row, (name, v) in zip(rows, measures.items(), strict=True):
        assert row[width:].split()[0] == f"{v.mean():.2f}" and row[:width].rstrip() == name
    grid = SimulationResult("road", "ctm", "no-control", "high", 2, {"TTS": np.ones((2, 2))}, grid=[{"a": 1}, {"a": 2}])
    assert grid.table().count("±") == 2 and "· a 1" in grid.table()
