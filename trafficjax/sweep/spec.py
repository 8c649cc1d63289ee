"""Sweep files: what varies, how, and what each trial runs (see docs/sweeps.md).

Every model is a pydantic model with ``extra="forbid"``; the job's arguments and every varied
value are checked against the job's CLI command at load time, so a sweep fails before Ray starts.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from trafficjax.errors import ConfigError, ScenarioError, SweepError
from trafficjax.sweep import jobs

Scalar = str | int | float | bool


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Distribution(Strict):
    """One random draw per sample: give exactly one of the four."""

    uniform: tuple[float, float] | None = None
    loguniform: tuple[float, float] | None = None
    randint: tuple[int, int] | None = None  # low inclusive, high exclusive
    choice: list[Scalar] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _one(self) -> Distribution:
        given = [k for k in ("uniform", "loguniform", "randint", "choice") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of uniform, loguniform, randint or choice (got {given or 'none'})")
        bounds = self.uniform or self.loguniform or self.randint
        if bounds is not None and not bounds[0] < bounds[1]:
            raise ValueError(f"{given[0]}: the low bound must be below the high one, got {list(bounds)}")
        if self.loguniform is not None and self.loguniform[0] <= 0:
            raise ValueError("loguniform bounds must be > 0")
        return self

    def draw(self, rng: np.random.Generator) -> Scalar:
        if self.uniform is not None:
            return float(rng.uniform(*self.uniform))
        if self.loguniform is not None:
            return float(np.exp(rng.uniform(*np.log(self.loguniform))))
        if self.randint is not None:
            return int(rng.integers(*self.randint))
        return self.choice[int(rng.integers(len(self.choice)))]


class SearchSpec(Strict):
    """The varied values: each case × every combination of ``grid`` × ``samples`` random draws."""

    cases: list[dict[str, Scalar | None]] = []  # option sets that go together (e.g. a learner variant)
    grid: dict[str, list[Scalar]] = {}
    random: dict[str, Distribution] = {}
    samples: int = Field(1, ge=1)
    seed: int = 0  # seeds the random draws, so a rerun (or --resume) sees the same trials

    @model_validator(mode="after")
    def _not_empty(self) -> SearchSpec:
        for name, values in self.grid.items():
            if not values:
                raise ValueError(f"grid.{name} is empty: give at least one value")
        if not self.grid and not self.random and not self.cases:
            raise ValueError("nothing varies: give value lists under grid, distributions under random, or cases")
        in_cases = {k for case in self.cases for k in case}
        both = sorted((set(self.grid) & set(self.random)) | (in_cases & (set(self.grid) | set(self.random))))
        if both:
            raise ValueError(f"{both} are varied twice (cases, grid, random); vary each option one way")
        if any(not case for case in self.cases):
            raise ValueError("a case is empty: give the options it sets")
        return self


class TrialSpec(Strict):
    cpus: int = Field(1, ge=1)  # Ray CPUs per trial; the trial gets one JAX CPU device per CPU
    retries: int = Field(0, ge=0)  # reruns of a crashed trial before the sweep reports it failed
    max_concurrent: int | None = Field(None, ge=1)  # at most this many at once (default: as CPUs allow)
    pin_cores: bool = True  # keep each trial's threads on `cpus` cores of its machine of its own


class SweepSpec(Strict):
    name: str = Field(min_length=1)
    job: Literal[jobs.JOBS]
    args: dict[str, Any] = {}  # options of `trafficjax JOB` that every trial shares
    evaluate: dict[str, Any] | None = None  # train only: options of `trafficjax evaluate`
    search: SearchSpec
    trial: TrialSpec = TrialSpec()
    metric: str = "VEHARR"  # the measure the summary figure shows


@dataclasses.dataclass(frozen=True)
class Trial:
    index: int
    name: str  # its folder under the sweep's --out
    values: dict[str, Any]  # the varied options
    case: str | None = None  # its case's options as `k=v,...` (None without cases)


@dataclasses.dataclass(frozen=True)
class Sweep:
    spec: SweepSpec
    source: str

    @property
    def varied(self) -> list[str]:
        """The table's varied columns: ``case`` (if there are cases), grid options, random ones."""
        search = self.spec.search
        return ["case"] * bool(search.cases) + [*search.grid, *search.random]

    def trials(self) -> list[Trial]:
        """Every combination, in a fixed order with fixed random draws (same file, same trials)."""
        search = self.spec.search
        rng = np.random.default_rng(search.seed)
        out = []
        for case in search.cases or [{}]:
            for combo in itertools.product(*search.grid.values()):
                for _ in range(search.samples):
                    values = {**case, **dict(zip(search.grid, combo, strict=True))}
                    values.update({name: d.draw(rng) for name, d in search.random.items()})
                    out.append(Trial(len(out), _trial_name(len(out), values), values, _label(case)))
        return out

    def job_args(self, trial: Trial) -> dict[str, Any]:
        return {**self.spec.args, **trial.values}


def _label(values: dict[str, Any]) -> str | None:
    def short(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    return ",".join(f"{k.removeprefix(jobs.SCENARIO_PREFIX)}={short(v)}" for k, v in values.items()) or None


def _trial_name(index: int, values: dict[str, Any]) -> str:
    return re.sub(r"[^A-Za-z0-9=.,_+-]+", "_", f"t{index:03d}-" + (_label(values) or ""))[:120]


def _check_jobs(sweep: Sweep) -> None:
    """Every shared and varied value against the job's command; the first trial's command line."""
    spec, source = sweep.spec, sweep.source
    fields = [(f"args.{k}", k, v) for k, v in spec.args.items()]
    fields += [(f"search.cases[{i}].{k}", k, v) for i, case in enumerate(spec.search.cases) for k, v in case.items()]
    fields += [(f"search.grid.{k}[{i}]", k, v) for k, vs in spec.search.grid.items() for i, v in enumerate(vs)]
    trials = sweep.trials()
    fields += [(f"search.random.{k}", k, t.values[k]) for k in spec.search.random for t in trials[:1]]
    for field, name, value in fields:
        if name in jobs.RESERVED[spec.job]:
            raise SweepError(
                f"{name} is not a sweep option: the sweep sets each trial's outputs (--out/<trial>/) and varies "
                "values through search",
                source=source,
                field=field,
            )
        if field.startswith(("search.grid", "search.random")) and name in spec.args:  # a case may override args
            raise SweepError(f"{name} is varied and also set in args; keep one", source=source, field=field)
        try:
            jobs.check_value(spec.job, name, value)
        except ConfigError as exc:
            raise SweepError(str(exc), source=source, field=field) from None
    if spec.evaluate is not None and spec.job != "train":
        raise SweepError("only a train job is evaluated; remove it", source=source, field="evaluate")
    for name, value in (spec.evaluate or {}).items():
        try:
            jobs.check_value("evaluate", name, value)
        except ConfigError as exc:
            raise SweepError(str(exc), source=source, field=f"evaluate.{name}") from None
    try:
        jobs.command_argv(spec.job, jobs.scenario_args(sweep.job_args(trials[0]), None))
    except ConfigError as exc:
        raise SweepError(str(exc), source=source, field="args") from None
    if any(k.startswith(jobs.SCENARIO_PREFIX) for k in sweep.job_args(trials[0])):
        for trial in trials:
            try:
                jobs.scenario_args(sweep.job_args(trial), None, refuse_inert=True)
            except (ConfigError, ScenarioError) as exc:
                raise SweepError(str(exc), source=source, field=f"trial {trial.name}") from None


def parse_sweep(data: Any, source: str = "<sweep>") -> Sweep:
    """Validate a sweep mapping (as read from YAML) and return a ``Sweep``."""
    from trafficjax.scenario.load import validate_mapping

    spec = validate_mapping(SweepSpec, data, source=source, error=SweepError, kind="sweep", docs="docs/sweeps.md")
    sweep = Sweep(spec, source)
    _check_jobs(sweep)
    return sweep


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep ``.yaml`` file."""
    from trafficjax.fileio import FileFormatError, read_yaml

    path = Path(path)
    if not path.is_file():
        raise SweepError("no such file", source=str(path))
    try:
        data = read_yaml(path)
    except FileFormatError as exc:
        raise SweepError(str(exc)) from None
    return parse_sweep(data, str(path))
