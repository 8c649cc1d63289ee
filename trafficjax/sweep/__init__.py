"""Sweeps: many ``simulate``/``train``/``compare`` trials from one file, run on Ray Tune.

Loading and checking a sweep needs no Ray; ``run_sweep`` needs the ``ray`` extra.
"""

from trafficjax.sweep.runner import run_sweep
from trafficjax.sweep.spec import Sweep, SweepSpec, Trial, load_sweep, parse_sweep

__all__ = ["Sweep", "SweepSpec", "Trial", "load_sweep", "parse_sweep", "run_sweep"]
