"""Seed i's measures do not depend on how many seeds run beside it, within a documented tolerance.

``batched_rollout`` sizes its episode chunks by the batch, and XLA's CPU code sums cells and
evaluates exp/pow in a width-dependent order and code path, so the last bits may move:
measured up to 3e-7 relative (mainz_a60, --seeds 2 vs 8 vs 520). docs/scenarios.md documents
the 1e-6 bound; the state of the traffic itself was bitwise the same in those runs.
"""

import numpy as np
import pytest

import trafficjax as tj

TOLERANCE = 1e-6  # relative, documented in docs/scenarios.md
ABSOLUTE = 1e-3  # in the measure's unit, for measures that are differences of large sums (a delay near 0 s)


@pytest.mark.parametrize(("scenario", "controller"), [("single_segment", "no-control"), ("merge_2to1", "mtfc")])
def test_seed_i_does_not_depend_on_the_batch(scenario, controller):
    runs = {n: tj.simulate(scenario, controller=controller, seeds=n, horizon_s=600).measures for n in (1, 3, 70)}
    for n in (3, 70):
        for name, values in runs[n].items():
            first = runs[1][name] if n == 3 else runs[3][name]
            np.testing.assert_allclose(values[: first.size], first, rtol=TOLERANCE, atol=ABSOLUTE, err_msg=name)
