"""Smoke test of the benchmark harness at tiny sizes (peers that are not installed are skipped)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import bench_ctm, corridor, run  # noqa: E402


def test_corridor_numpy_ctm_matches_trafficjax():
    """The NumPy baseline simulates the same traffic as trafficjax (same cells, FD and merges)."""
    import trafficjax as tj
    from trafficjax.scenario import parse_scenario

    scenario = parse_scenario(corridor.scenario_dict(1))
    measures = tj.simulate(scenario, seeds=1, horizon_s=600.0).measures
    numpy = corridor.NumpyCTM(1).run(2, horizon_s=600.0)
    for name in ("VEHARR", "TTS"):
        np.testing.assert_allclose(numpy[name], measures[name][0], rtol=1e-4)


def test_corridor_unsim_matches_trafficjax():
    """UNsim's link transmission model of the corridor lands within 2 % of trafficjax's CTM."""
    pytest.importorskip("unsim")
    import trafficjax as tj
    from trafficjax.scenario import parse_scenario

    measures = tj.simulate(parse_scenario(corridor.scenario_dict(1)), seeds=1, horizon_s=600.0).measures
    params, config = corridor.unsim_problem(1, horizon_s=600.0)
    peer = corridor.unsim_measures(params, config)
    assert config.tsize == 120 and measures["TTS"][0] > 10.0
    for name in ("VEHARR", "TTS"):
        assert float(peer[name]) == pytest.approx(measures[name][0], rel=0.02), name


def test_bench_ctm_quick(tmp_path):
    out = tmp_path / "ctm.json"
    items = ["engine", "engine-2dev", "second-2"]
    assert bench_ctm.main(["--quick", "--batches", "8", "--items", *items, "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    by = {(r["item"], r["batch"]): r for r in rows}
    assert set(by) == {(item, 8) for item in items}
    for row in rows:
        assert row["episodes_per_s"] > 0 and row["cell_updates_per_s"] > 0 and row["peak_rss_mb"] > 0
    # Two devices split the batch and give the same measures as one; the floor item's rider class
    # leaves the one class's measures as they are (a NaN or inf in its sums would not).
    for item in ("engine-2dev", "second-2"):
        for name in ("VEHARR", "TTS"):
            assert by[(item, 8)]["measures_mean"][name] == pytest.approx(by[("engine", 8)]["measures_mean"][name])


def test_peers_quick(tmp_path):
    out = tmp_path / "peers.json"
    items = ["trafficjax", "uxsim-cpp", "numpy", "metanet", "sym-metanet-mapaccum", "dqn"]
    assert run.main(["--quick", "--items", *items, "--out", str(out)]) == 0
    payload = json.loads(out.read_text())
    rows = {r["item"]: r for r in payload["rows"]}
    assert {"trafficjax", "numpy", "metanet", "dqn"} <= set(rows)
    has_uxsim = importlib.util.find_spec("uxsim") is not None
    assert ("uxsim-cpp" in rows) == has_uxsim
    assert ("uxsim" in payload["skipped"]) != has_uxsim
    assert rows["numpy"]["measures"]["VEHARR"] == pytest.approx(rows["trafficjax"]["measures"]["VEHARR"], rel=1e-4)
    has_sym_metanet = all(importlib.util.find_spec(m) is not None for m in ("sym_metanet", "casadi"))
    assert ("sym-metanet-mapaccum" in rows) == has_sym_metanet
    assert ("sym-metanet" in payload["skipped"]) != has_sym_metanet
    if has_sym_metanet:  # the same traffic: float64 CasADi against float32 trafficjax
        tts = rows["metanet"]["measures"]["TTS"]
        assert rows["sym-metanet-mapaccum"]["measures"]["TTS"] == pytest.approx(tts, rel=1e-4)
        assert any(x["pair"].endswith("/ sym-metanet-mapaccum") for x in payload["ratios"])
    dqn = rows["dqn"]
    assert dqn["batch"] == 4 and dqn["control_steps_per_s"] > 0 and dqn["gradient_steps_per_s"] > 0
    # The rates are per episode of all environments: control steps = decisions × envs.
    decisions = dqn["control_steps_per_episode"] / dqn["batch"]
    assert decisions == pytest.approx(round(decisions)) and decisions >= 1
    text = out.with_suffix(".md").read_text()
    assert text.startswith("trafficjax against peers")
    assert "#### METANET on hegyi2005" in text and "#### DQN training" in text


def test_metanet_peer_matches_trafficjax():
    """sym-metanet's hegyi2005 (step loop, mapaccum, mapped over episodes) gives trafficjax's TTS."""
    pytest.importorskip("sym_metanet")
    pytest.importorskip("casadi")
    import trafficjax as tj
    from benchmarks import metanet_peer

    step, x0, segments, step_s = metanet_peer.step_function()
    assert segments == 6 and step_s == 10.0
    steps = 60
    demand = metanet_peer.demands(steps)
    assert demand[:, 0] == pytest.approx([3500.0, 500.0])
    assert demand[1, 54] == pytest.approx(1500.0)  # the ramp's peak from 540 s
    loop = metanet_peer.loop_episode(step, x0, demand)
    single = np.asarray(metanet_peer.mapaccum_function(step, steps)(x0, demand))[-1, 0]
    mapped = metanet_peer.mapaccum_function(step, steps, batch=2)(np.tile(x0[:, None], (1, 2)), np.tile(demand, (1, 2)))
    assert single == pytest.approx(loop, rel=1e-12)
    np.testing.assert_allclose(np.asarray(mapped)[-1], loop, rtol=1e-12)
    # TTS counts the initial state: T·(Σ ρ·L·λ + Σ w) at k = 0 is 10/3600 h × 2 × (22+22+22.5+24+30+32) veh.
    first = metanet_peer.loop_episode(step, x0, demand[:, :1])
    assert first == pytest.approx(10.0 / 3600.0 * 2.0 * 152.5)
    measures = tj.simulate(tj.load_scenario("hegyi2005"), model="metanet", seeds=1, horizon_s=steps * step_s).measures
    assert loop == pytest.approx(float(measures["TTS"][0]), rel=1e-5)


def test_derivative_modes_agree_and_pair_each_engines_faster_mode():
    import jax.numpy as jnp

    from benchmarks.peers_report import ratios

    f = lambda x: x**3  # noqa: E731  d/dx at 2: 12
    for mode in ("grad", "jvp"):
        value, slope = run.derivative(f, mode)(jnp.float32(2.0))
        assert (float(value), float(slope)) == (8.0, 12.0)
    with pytest.raises(ValueError, match="mode"):
        run.derivative(f, "hessian")
    seconds = {"trafficjax-grad": 4.0, "trafficjax-jvp": 1.0, "unsim-grad": 6.0, "unsim-jvp": 3.0}
    rows = [{"item": k, "batch": 1, "median_s": s, "episodes_per_s": 1 / s} for k, s in seconds.items()]
    pairs = {x["pair"]: x for x in ratios(rows)}
    assert pairs["TTS derivative, reverse mode: trafficjax / unsim"]["ratio"] == pytest.approx(1.5)
    assert pairs["TTS derivative, forward mode: trafficjax / unsim"]["ratio"] == pytest.approx(3.0)
    fastest = pairs["TTS derivative, each one's faster mode: trafficjax (trafficjax-jvp) / unsim (unsim-jvp)"]
    assert fastest["ratio"] == pytest.approx(3.0) and fastest["met"]


def test_bench_envs_quick(tmp_path):
    from benchmarks import bench_envs

    out = tmp_path / "envs.json"
    items = ["single", "ma-functional"] + (["ma-parallel"] if importlib.util.find_spec("pettingzoo") else [])
    assert bench_envs.main(["--quick", "--items", *items, "--out", str(out)]) == 0
    payload = json.loads(out.read_text())
    assert set(payload["median_steps_per_s"]) == set(items)
    for item in items:
        (run,) = payload["rounds"][item]
        assert run["steps_per_s"] > 0 and run["steps_per_cpu_s"] > 0 and run["compile_s"] > 0
