"""SUMO cross-check: export round trip, closed loop, measures from SUMO outputs, named errors."""

import sys

import numpy as np
import pytest

from trafficjax import load_scenario
from trafficjax.errors import ConfigError, ScenarioError
from trafficjax.metrics import MEASURES
from trafficjax.sumo import require_sumo
from trafficjax.sumo.crosscheck import kendall_tau
from trafficjax.sumo.export import export
from trafficjax.sumo.loop import run_episode
from trafficjax.sumo.measures import free_flow_time, measures_from_outputs

TRIPINFO = """<tripinfos>
  <tripinfo id="o0.0.0" depart="0.00" arrival="100.00" duration="100.00" routeLength="2000.00"
            waitingTime="10.00" waitingCount="2" timeLoss="30.00" departDelay="0.00">
    <emissions CO2_abs="200000.0"/>
  </tripinfo>
  <tripinfo id="o1.0.0" depart="20.00" arrival="120.00" duration="100.00" routeLength="2000.00"
            waitingTime="0.00" waitingCount="0" timeLoss="10.00" departDelay="5.00">
    <emissions CO2_abs="100000.0"/>
  </tripinfo>
  <tripinfo id="o0.1.0" depart="150.00" arrival="-1" duration="50.00" routeLength="500.00"
            waitingTime="20.00" waitingCount="1" timeLoss="35.00" departDelay="0.00">
    <emissions CO2_abs="100000.0"/>
  </tripinfo>
</tripinfos>"""

SUMMARY = """<summary>
  <step time="0.00" loaded="1" inserted="1" running="1" waiting="0" ended="0" arrived="0"/>
  <step time="1.00" loaded="3" inserted="1" running="1" waiting="2" ended="0" arrived="0"/>
  <step time="2.00" loaded="4" inserted="3" running="1" waiting="1" ended="2" arrived="2"/>
</summary>"""


def test_measures_from_a_hand_built_tripinfo(tmp_path):
    (tmp_path / "trip.xml").write_text(TRIPINFO)
    (tmp_path / "sum.xml").write_text(SUMMARY)
    free_time = free_flow_time(
        [["a", "b"], ["c"]], {"a": 1000.0, "b": 1000.0, "c": 2000.0}, {"a": 20.0, "b": 10.0, "c": 40.0}
    )
    m = measures_from_outputs(tmp_path / "trip.xml", tmp_path / "sum.xml", 1.0, free_time)
    served = 2 + 1  # arrived + running at the end
    assert list(m) == list(MEASURES)  # the same names, in the same order, as CTM and METANET
    assert m["VEHARR"] == 2 and m["VEHACT"] == 1 and m["DEMANDLATENT"] == 1
    assert m["DISTTOT"] == pytest.approx(4.5)  # km
    assert m["SPEEDAVG"] == pytest.approx(4.5 / (250 / 3600))
    assert m["STOPSTOT"] == 3 and m["STOPSAVG"] == pytest.approx(3 / served)
    assert m["DELAYTOT"] == pytest.approx(75 / 3600) and m["DELAYAVG"] == pytest.approx(75 / served)
    assert m["DELAYSTOPTOT"] == pytest.approx(30 / 3600) and m["DELAYSTOPAVG"] == pytest.approx(10.0)
    assert m["DELAYLATENT"] == pytest.approx(3 / 3600)  # 0 + 2 + 1 vehicles waiting, 1 s each
    assert m["TRAVTMAVG"] == pytest.approx(250 / served)
    assert m["TTS"] == pytest.approx(250 / 3600 + 3 / 3600)
    # free-flow times: o0 2000 m = 50 + 100 s, o1 2000 m at 40 m/s = 50 s, o0 500 m = 25 s
    assert m["DELAYTOT_FREESPEED"] == pytest.approx((250 - 225) / 3600)
    assert m["DELAYAVG_FREESPEED"] == pytest.approx(25 / served)
    assert m["CO2TOT"] == pytest.approx(0.4 * (served + 1) / served)  # kg, latent-normalised
    assert m["EMISSIONSCO2"] == pytest.approx(400.0 / 4500.0 * (served + 1) / served)  # g/veh·m


def test_kendall_tau_by_hand():
    assert kendall_tau([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert kendall_tau([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert kendall_tau([1, 2, 3], [1, 3, 2]) == pytest.approx(1 / 3)  # 2 concordant, 1 discordant pair
    assert kendall_tau([1, 2, np.nan, 3], [3, 2, 1, 0]) == pytest.approx(-1.0)  # a missing controller is left out


def test_missing_sumo_is_a_named_error(monkeypatch, tmp_path):
    import importlib.util

    from trafficjax.cli import main
    from trafficjax.experiments.report import _section_sumo
    from trafficjax.sumo.crosscheck import reproduce_stage

    monkeypatch.setitem(sys.modules, "libsumo", None)  # import libsumo now raises ImportError
    with pytest.raises(ConfigError, match="pip install"):
        require_sumo("libsumo")
    assert main(["sumo", "run", "merge_2to1"]) == 2
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    stage = reproduce_stage(tmp_path, ["merge_2to1"], 1, "all", {})  # reproduce --full skips the stage
    assert "pip install" in stage["skipped"] and "pip install" in "".join(_section_sumo(tmp_path, stage))


@pytest.fixture
def sumolib():
    """SUMO's Python tools; the tests that run SUMO skip cleanly without the extra."""
    pytest.importorskip("libsumo")
    pytest.importorskip("sumo")
    return pytest.importorskip("sumolib")


@pytest.mark.parametrize("name", ["merge_2to1", "mainz_a60"])
def test_export_round_trips(name, tmp_path, sumolib):
    sc = load_scenario(name)
    ex = export(sc, tmp_path, horizon_s=60.0)
    net = sumolib.net.readNet(str(ex.net))
    for lk in sc.spec.links:
        edges = [net.getEdge(e) for e in ex.layout.link_edges[lk.id]]
        assert sum(e.getLength() for e in edges) == pytest.approx(lk.length_m, abs=0.05), lk.id
        assert {e.getLaneNumber() for e in edges} == {lk.lanes}, lk.id
        assert [e.getSpeed() * 3.6 for e in edges] == pytest.approx([lk.free_speed_kmh] * len(edges)), lk.id
    for tls in ex.layout.signal_tls:
        assert net.getTLS(tls) is not None
    assert ex.counts.sum() > 0


def test_closed_loop_conserves_vehicles_and_applies_limits(tmp_path, sumolib):
    runs = {
        c: run_episode("merge_2to1", c, tmp_path / c[:5], horizon_s=600.0) for c in ("no-control", "fixed-speed:40")
    }
    for run in runs.values():
        end = run.final_counts
        assert end["loaded"] == run.offered_veh > 0
        assert end["arrived"] + end["running"] + end["waiting"] == run.offered_veh
    net = load_scenario("merge_2to1").network
    approach = net.topo.link_cells("approach_a")[:5]  # upstream of any merge queue
    limited = runs["fixed-speed:40"].speed_kmh[2:, approach]
    assert limited.max() <= 40.5
    assert limited.mean() < runs["no-control"].speed_kmh[2:, approach].mean() - 40.0
    n_cells = net.topo.n_cells
    assert run.speed_kmh.shape == run.density_vpkmpl.shape == run.outflow_vph.shape == (10, n_cells)
    assert np.all(run.density_vpkmpl >= 0) and np.all(np.isfinite(run.speed_kmh))


def test_unknown_controller_and_inexpressible_scenario_are_named_errors(tmp_path, sumolib):
    with pytest.raises(ConfigError, match="unknown controller 'nope'"):
        run_episode("merge_2to1", "nope", tmp_path)
    with pytest.raises(ScenarioError, match=r"destinations\[0\]\.capacity_vph"):
        export("single_segment", tmp_path)


def test_crosscheck_writes_the_table_and_tau(tmp_path, sumolib):
    from trafficjax.sumo.crosscheck import crosscheck

    report = crosscheck("merge_2to1", "fixed-speed:30", seeds=1, out=tmp_path, horizon_s=240.0)
    assert report["controllers"] == ["no-control", "fixed-speed:30"]
    assert set(report["tables"]) == {"ctm", "metanet", "sumo"}
    for model in ("ctm", "metanet", "sumo"):  # 30 km/h everywhere: slower than no control in every model
        assert report["change_pct"]["SPEEDAVG"][model]["fixed-speed:30"] < -30.0
        assert report["change_pct"]["SPEEDAVG"][model]["no-control"] == 0.0
    assert set(report["kendall_tau"]) == {"ctm-sumo", "metanet-sumo"}
    assert report["kendall_tau"]["ctm-sumo"]["TTS"] == pytest.approx(1.0)  # both rank no control first
    assert all((tmp_path / f"crosscheck.{ext}").is_file() for ext in ("json", "md", "png"))
