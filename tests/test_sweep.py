"""Sweeps: named errors for bad sweep files (no Ray needed); with the ``ray`` extra, a 2-trial
sweep on a private local Ray instance, and ``--resume`` after the driver was killed."""

from __future__ import annotations

import contextlib
import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from trafficjax.errors import ConfigError, SweepError
from trafficjax.sweep.spec import load_sweep, parse_sweep

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "examples" / "sweeps" / "smoke.yaml"
BASE = {
    "name": "t",
    "job": "simulate",
    "args": {"scenario": "single_segment", "seeds": 2},
    "search": {"grid": {"controller": ["no-control", "fixed-speed:60"]}},
}


def _with(path: list[str], value) -> dict:
    data = copy.deepcopy(BASE)
    node = data
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "fragment"),
    [
        (["colour"], "red", "colour: unknown key"),
        (["search", "grid"], {}, "nothing varies"),
        (["search", "grid", "controller"], [], "grid.controller is empty"),
        (["job"], "fly", "job: Input should be 'simulate', 'train' or 'compare'"),
        (["search", "grid", "horizon"], [600, "long"], "search.grid.horizon[1]: horizon takes a number, got 'long'"),
        (["search", "grid", "seed"], [0, 1.5], "search.grid.seed[1]: seed takes an integer, got 1.5"),
        (["args", "compliance"], [0.5], "args.compliance: compliance takes a number"),
        (["search", "grid", "speed"], [1], "unknown option 'speed' of simulate"),
        (["search", "grid", "seeds"], [1, 2], "seeds is varied and also set in args"),
        (["args", "json"], "x.json", "args.json: json is not a sweep option"),
        (["trial", "cpus"], 0, "trial.cpus: Input should be greater than or equal to 1"),
        (["search", "random", "compliance"], {"uniform": [1.0, 0.5]}, "low bound must be below"),
        (["evaluate"], {"seeds": 2}, "evaluate: only a train job is evaluated"),
    ],
)
def test_bad_sweep_files_get_named_errors(path, value, fragment):
    with pytest.raises(SweepError) as err:
        parse_sweep(_with(path, value), "bad.yaml")
    assert str(err.value).startswith("bad.yaml: ")
    assert fragment in str(err.value)


def test_a_scenario_field_that_changes_nothing_is_refused():
    data = copy.deepcopy(BASE)
    data["args"]["scenario.link_defaults.free_speed_kmh"] = 80  # shadowed: the link sets its own speed
    data["search"]["grid"] = {"scenario.links.road.free_speed_kmh": [90, 105]}
    with pytest.raises(SweepError, match=r"scenario.link_defaults.free_speed_kmh: changes nothing that single_segment"):
        parse_sweep(data, "bad.yaml")
    data["args"]["scenario.link_defaults.free_speed_kmh"] = 100  # the file's own value: no edit, no error
    parse_sweep(data, "ok.yaml")


def test_cli_reports_a_bad_sweep_file_in_one_line(tmp_path, capsys):
    from trafficjax.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_with(["search", "grid", "seeds"], [1, "two"])))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trafficjax sweep: error: ") and "seeds" in err[0]
    assert not (tmp_path / "out").exists()


def test_train_options_come_from_the_train_command():
    data = {
        "name": "t",
        "job": "train",
        "args": {"scenario": "single_segment", "episodes": 1},
        "evaluate": {"seeds": 2},
        "search": {"grid": {"reward": ["study", "throughput"], "vdn": [True, False]}},
    }
    sweep = parse_sweep(data)
    values = [t.values for t in sweep.trials()]
    assert values[:2] == [{"reward": "study", "vdn": True}, {"reward": "study", "vdn": False}]
    data["search"]["grid"]["reward"] = ["study", "fast"]
    with pytest.raises(SweepError, match=r"search.grid.reward\[1\]: reward='fast' is not one of"):
        parse_sweep(data)
    data["search"]["grid"] = {"vdn": ["yes"]}
    with pytest.raises(SweepError, match="vdn is a flag: give true or false"):
        parse_sweep(data)


def test_random_draws_are_fixed_by_the_sweep_seed():
    data = _with(["search", "random"], {"compliance": {"uniform": [0.2, 1.0]}, "seed": {"randint": [0, 100]}})
    data["search"]["samples"] = 3
    first, again = parse_sweep(data).trials(), parse_sweep(copy.deepcopy(data)).trials()
    assert len(first) == 2 * 3 and first == again
    assert all(0.2 <= t.values["compliance"] < 1.0 and 0 <= t.values["seed"] < 100 for t in first)
    assert len({t.name for t in first}) == 6
    data["search"]["seed"] = 1
    assert parse_sweep(data).trials() != first


def test_shipped_sweep_files_load():
    for path in sorted((ROOT / "examples" / "sweeps").glob("*.yaml")):
        assert load_sweep(path).trials(), path


# --- with Ray --------------------------------------------------------------------------------


def _sweep_cli(*args: str, env: dict | None = None, **popen) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    cmd = [sys.executable, "-m", "trafficjax.cli", "sweep", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **popen)


def _run(*args: str) -> str:
    proc = _sweep_cli(*args)
    output, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, output
    return output


def _table(out: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in json.loads((out / "results.json").read_text())]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    pytest.importorskip("ray.tune")
    out = tmp_path_factory.mktemp("smoke")
    return out, _run(str(SMOKE), "--out", str(out))


def test_two_trial_sweep_matches_simulate(smoke_run):
    from trafficjax import simulate

    out, output = smoke_run
    assert "[2/2]" in output
    rows = _table(out)
    assert [r["controller"] for r in rows] == ["no-control", "fixed-speed:60"]
    records = [json.loads(p.read_text()) for p in sorted(out.glob("t*/measures.json"))]
    assert [r["jax_devices"] for r in records] == [1, 1]  # one device per trial CPU, reused worker or not
    held = [r["cores"] for r in records if r["cores"] is not None]  # None: every core held by other tests' trials
    assert all(len(c) == 1 and set(c) <= os.sched_getaffinity(0) for c in held)
    for row in rows:
        direct = simulate("single_segment", controller=row["controller"], seeds=4, horizon_s=600)
        for name in ("VEHARR", "TTS", "DELAYAVG"):
            assert row[f"{name}_mean"] == pytest.approx(float(direct.measures[name].mean()), rel=1e-6)
    assert (out / "summary.png").read_bytes()[:4] == b"\x89PNG"
    assert "results.csv" in output
    again = _sweep_cli(str(SMOKE), "--out", str(out))
    assert again.wait(timeout=120) == 2
    assert "add --resume to continue it" in again.stdout.read()


def test_resume_after_killed_driver_keeps_finished_trials(smoke_run, tmp_path):
    data = yaml.safe_load(SMOKE.read_text())
    data["trial"]["max_concurrent"] = 1  # so that one trial is unfinished when the driver dies
    sweep_file, out = tmp_path / "smoke1.yaml", tmp_path / "out"
    sweep_file.write_text(yaml.safe_dump(data))
    driver = _sweep_cli(str(sweep_file), "--out", str(out), start_new_session=True)
    first = out / "t000-controller=no-control" / "measures.json"
    try:
        deadline = time.monotonic() + 240
        while not first.is_file() and driver.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
        assert first.is_file(), driver.stdout.read()
        kept = first.read_text()
        assert not (out / "t001-controller=fixed-speed_60" / "measures.json").exists()
    finally:
        time.sleep(1)
        with contextlib.suppress(ProcessLookupError):  # Ray's agents outlive a killed driver for a minute
            os.killpg(driver.pid, signal.SIGKILL)
    _run(str(sweep_file), "--out", str(out), "--resume")
    assert first.read_text() == kept  # the finished trial was not redone
    assert _table(out) == _table(smoke_run[0])


def _writer_of(path: Path) -> int | None:
    """The process whose standard output is ``path`` (a trial's worker writes its log there)."""
    for fd1 in Path("/proc").glob("[0-9]*/fd/1"):
        with contextlib.suppress(OSError):
            if os.readlink(fd1) == str(path):
                return int(fd1.parts[2])
    return None


@pytest.mark.skipif(not Path("/proc/self/fd/1").exists(), reason="finds the trial's worker through /proc")
def test_a_crashed_trial_is_rerun(smoke_run, tmp_path):
    data = yaml.safe_load(SMOKE.read_text())
    data["trial"].update(max_concurrent=1, retries=1)
    sweep_file, out = tmp_path / "retry.yaml", tmp_path / "out"
    sweep_file.write_text(yaml.safe_dump(data))
    # without the compile cache the second trial compiles its own program: it runs long enough to be caught
    driver = _sweep_cli(str(sweep_file), "--out", str(out), env={"TRAFFICJAX_NO_COMPILE_CACHE": "1"})
    log = out / "t001-controller=fixed-speed_60" / "log.txt"
    deadline, worker = time.monotonic() + 240, None
    while worker is None and driver.poll() is None and time.monotonic() < deadline:
        worker = _writer_of(log) if log.is_file() else None
        time.sleep(0.02)
    assert worker is not None, "the second trial never started"
    os.kill(worker, signal.SIGKILL)  # the trial's process dies mid-run, as on a crash or an OOM kill
    output, _ = driver.communicate(timeout=300)
    assert driver.returncode == 0, output
    record = json.loads((log.parent / "measures.json").read_text())
    assert record["pid"] != worker  # rerun in a new process
    assert _table(out) == _table(smoke_run[0])


# --- one batch across processes (jax.distributed, no Ray) --------------------------------------


def test_shards_cover_the_batch_once():
    from trafficjax.simulate import shard_episodes

    for seeds, count in ((5, 2), (7, 3), (4, 4)):
        bounds = [shard_episodes(seeds, i, count) for i in range(count)]
        assert bounds[0][0] == 0 and bounds[-1][1] == seeds
        assert all(a[1] == b[0] and b[1] - b[0] >= 1 for a, b in zip(bounds, bounds[1:], strict=False))
    with pytest.raises(ConfigError, match="count <= seeds"):
        shard_episodes(2, 0, 3)


def test_two_process_distributed_batch_equals_one_process(tmp_path):
    import socket

    from trafficjax import simulate

    with socket.socket() as s:  # a free loopback port for the coordinator
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["merge_2to1", "--seeds", "5", "--horizon", "300", "--coordinator", f"127.0.0.1:{port}", "--processes", "2"]
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "trafficjax.sweep.distributed", *args, "--process-id", str(i)]
            + ["--json", str(tmp_path / f"p{i}.json")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for i in range(2)
    ]
    outputs = [p.communicate(timeout=240)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outputs
    gathered = [json.loads((tmp_path / f"p{i}.json").read_text()) for i in range(2)]
    assert gathered[0] == gathered[1] and gathered[0]["seeds"] == 5
    single = simulate("merge_2to1", seeds=5, horizon_s=300)
    for name, values in single.measures.items():  # abs: a near-zero measure (free-flow delay) is not compared by ratio
        expected = pytest.approx([float(v) for v in values], rel=1e-6, abs=1e-6)
        assert gathered[0]["measures"][name]["values"] == expected, name


# --- cores (no Ray needed) -------------------------------------------------------------------


def _claim_in_child(n: int, env: dict) -> str:
    code = "import sys; from trafficjax.sweep.cores import claim_cores; print(claim_cores(int(sys.argv[1])))"
    done = subprocess.run([sys.executable, "-c", code, str(n)], env=env, capture_output=True, text=True, check=True)
    return done.stdout.strip()


def test_a_claimed_core_is_not_given_to_another_process(tmp_path, monkeypatch):
    from trafficjax.sweep import cores

    monkeypatch.setenv("TRAFFICJAX_CORE_LOCKS", str(tmp_path))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    machine = tuple(sorted(os.sched_getaffinity(0)))
    mine = cores.claim_cores(1)
    try:
        assert mine == machine[:1]
        assert cores.claim_cores(1) == mine  # a second call keeps what is held
        assert _claim_in_child(len(machine), env) == "None"  # one core is taken
        if len(machine) > 1:
            assert _claim_in_child(1, env) == str(machine[1:2])  # the lowest free one
    finally:
        cores.release_cores()
    assert _claim_in_child(len(machine), env) == str(machine)  # released, and a dead child's lock too


def test_pinning_holds_every_thread_of_the_process():
    code = """
import os, threading
from trafficjax.sweep.cores import pin_process
stop = threading.Event()
worker = threading.Thread(target=stop.wait)
worker.start()  # a thread that exists before the pinning
core = min(os.sched_getaffinity(0))
pin_process((core,))
later = threading.Thread(target=stop.wait)
later.start()  # and one started afterwards
print(sorted({tuple(sorted(os.sched_getaffinity(int(t)))) for t in os.listdir("/proc/self/task")}), core)
stop.set()
"""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    tasks, core = out.rsplit(" ", 1)
    assert tasks == str([(int(core),)])
