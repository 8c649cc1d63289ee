"""The study's Table 1 beside ours, from the one data file."""

from __future__ import annotations

import numpy as np

from trafficjax.experiments.study import side_by_side, study_table1
from trafficjax.metrics import MEASURES


def test_data_file_holds_three_columns_in_our_units():
    table = study_table1()["table1"]
    assert set(table) == {"no_control", "src", "src_tl"}
    assert all(m in MEASURES for m in table["no_control"])
    nc = table["no_control"]
    # The study's own identities hold in our units: DELAYAVG = DELAYTOT / served, SPEEDAVG = DISTTOT / VHT.
    served = nc["VEHARR"][0] + nc["VEHACT"][0]
    assert abs(nc["DELAYTOT"][0] * 3600 / served / nc["DELAYAVG"][0] - 1) < 0.01
    assert abs(nc["DISTTOT"][0] / (nc["TRAVTMAVG"][0] * served / 3600) / nc["SPEEDAVG"][0] - 1) < 0.01


def test_side_by_side_changes_against_no_control():
    ours = {
        "no-control": {"VEHARR": np.array([1000.0, 1000.0]), "DELAYAVG": np.array([500.0, 500.0])},
        "src": {"VEHARR": np.array([1100.0, 1100.0]), "DELAYAVG": np.array([450.0, 450.0])},
    }
    text = side_by_side(ours)
    veharr = next(line for line in text.splitlines() if line.startswith("| VEHARR "))
    cells = [c.strip() for c in veharr.strip("|").split("|")]
    assert cells[2:] == ["2,227", "1,000", "+5.0 %", "+10.0 %", "+2.9 %", "–"]
    delay = next(line for line in text.splitlines() if line.startswith("| DELAYAVG "))
    assert "-7.7 %" in delay and "-10.0 %" in delay  # the study's 527.20 vs 571.42, ours 450 vs 500
    assert "| STOPSAVG (proxy) |" in text
