"""The tests compile at LLVM optimisation level 0 (tests/conftest.py); users run XLA's default.
Both give the same measures to float32 round-off."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = [("merge_2to1", "alinea", "ctm"), ("merge_2to1", "backpressure", "metanet")]
MEASURES = """
import json, sys
import numpy as np
import trafficjax as tj


def measures(cases):
    runs = (tj.simulate(s, controller=c, model=m, seeds=2, horizon_s=900.0) for s, c, m in cases)
    return [{k: np.asarray(v).tolist() for k, v in run.measures.items()} for run in runs]


if __name__ == "__main__":
    print(json.dumps(measures(json.loads(sys.argv[1]))))
"""


def test_default_optimisation_level_gives_the_tested_numbers():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env["XLA_FLAGS"] = env.get("XLA_FLAGS", "").replace("--xla_backend_optimization_level=0", "").strip()
    if not env["XLA_FLAGS"]:
        del env["XLA_FLAGS"]  # XLA reads an empty value as a file name
    done = subprocess.run(
        [sys.executable, "-c", MEASURES, json.dumps(CASES)], env=env, capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr[-2000:]
    default = json.loads(done.stdout.splitlines()[-1])
    here: dict = {}
    exec(MEASURES, here)  # the same runs in this process, at the tests' level
    for case, ours, theirs in zip(CASES, here["measures"](CASES), default, strict=True):
        assert set(ours) == set(theirs)
        for name, value in ours.items():
            # 1e-3 absolute: measures that are zero up to round-off (e.g. DEMANDLATENT, ~1e-8)
            np.testing.assert_allclose(value, theirs[name], rtol=2e-5, atol=1e-3, err_msg=f"{case}: {name}")
