"""The job of one trial: a ``simulate``, ``train`` (+ ``evaluate``) or ``compare`` run.

A job's arguments are the options of the CLI command of the same name (``trafficjax simulate
--help``; dashes as underscores), checked against that command's own parser, so a sweep file
accepts exactly what the command line does. Each job runs in the calling process and returns
its measures as ``{name: {"mean", "std", "values"}}``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import functools
import importlib
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from trafficjax.errors import ConfigError, ScenarioError

JOBS = ("simulate", "train", "compare")
# Options a sweep file cannot set: the sweep sets the trial's outputs (and train's resume/force on a
# retry) itself, and varies values through its search (not simulate's --vary).
RESERVED = {
    "simulate": {"json", "plot"},
    "train": {"out", "resume", "force"},
    "compare": {"out"},
    "evaluate": {"checkpoint"},
}
# What a train trial reports: the greedy policy's measures and their change against no control.
CHANGE_MEASURES = ("VEHARR", "DELAYAVG", "TTS", "SPEEDAVG")
SCENARIO_PREFIX = "scenario."  # `scenario.merge.capacity_drop.epsilon`: a field of the scenario file


@functools.cache
def command_options(command: str) -> dict[str, argparse.Action]:
    """The options of ``trafficjax COMMAND`` by destination name (positionals included)."""
    parser = argparse.ArgumentParser(prog="trafficjax")
    sub = parser.add_subparsers()
    actions = importlib.import_module(f"trafficjax.commands.{command}").add_parser(sub)._actions
    return {a.dest: a for a in actions if a.dest != "help" and a.dest not in RESERVED[command]}


def _kind(action: argparse.Action) -> str:
    return {int: "an integer", float: "a number"}.get(action.type, "a single value")


def check_value(command: str, name: str, value: Any) -> None:
    """Raise ``ConfigError`` unless ``value`` is one the command's option ``name`` accepts."""
    if name.startswith(SCENARIO_PREFIX):
        return  # checked with the whole patched scenario (``scenario_args``)
    options = command_options(command)
    if name not in options:
        raise ConfigError(f"unknown option {name!r} of {command}; options: {sorted(options)}")
    action = options[name]
    if action.nargs == 0:  # a flag (store_true)
        if not isinstance(value, bool):
            raise ConfigError(f"{name} is a flag: give true or false, got {value!r}")
        return
    if value is None:
        if action.required:
            raise ConfigError(f"{name} is required")
        return
    if isinstance(value, (dict, list, bool)) and action.type is not bool:
        raise ConfigError(f"{name} takes {_kind(action)}, got {value!r}")
    converted = value
    if action.type is not None:
        try:
            converted = action.type(str(value))
        except (TypeError, ValueError, ConfigError):
            raise ConfigError(f"{name} takes {_kind(action)}, got {value!r}") from None
        if action.type in (int, float) and converted != value and not isinstance(value, str):
            raise ConfigError(f"{name} takes {_kind(action)}, got {value!r}")
    if action.choices is not None and converted not in action.choices:
        raise ConfigError(f"{name}={value!r} is not one of {list(action.choices)}")


def command_argv(command: str, args: dict[str, Any]) -> list[str]:
    """``args`` as the command line of ``trafficjax COMMAND`` (flags only when true)."""
    options = command_options(command)
    missing = [n for n, a in options.items() if a.required and n not in args]
    if missing:
        raise ConfigError(f"{command} needs {missing}")
    argv = [command]
    for name, value in args.items():
        check_value(command, name, value)
        action = options[name]
        if not action.option_strings:
            argv.append(str(value))
        elif isinstance(action, argparse.BooleanOptionalAction):  # --flag / --no-flag
            argv.append(action.option_strings[0 if value else 1])
        elif action.nargs == 0:
            argv += [action.option_strings[-1]] if value else []
        elif value is not None:
            argv += [action.option_strings[-1], str(value)]
    return argv


def patch_scenario(data: dict, overrides: dict[str, Any]) -> dict:
    """A copy of a scenario mapping with dotted-path fields set (``None`` deletes a field); a
    path step into a list picks the item of that ``id`` (or that index)."""
    data = copy.deepcopy(data)
    for dotted, value in overrides.items():
        *steps, last = dotted.removeprefix(SCENARIO_PREFIX).split(".")
        node = data
        for step in steps:
            node = _step(node, step, dotted)
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    return data


def _step(node, step: str, dotted: str):
    if isinstance(node, dict):
        return node.setdefault(step, {})
    if isinstance(node, list):
        for item in node:
            if isinstance(item, dict) and item.get("id") == step:
                return item
        if step.isdigit() and int(step) < len(node):
            return node[int(step)]
    raise ConfigError(f"{dotted}: the scenario has no {step!r} there")


def _model_inputs(scenario) -> list:
    """What a run of ``scenario`` reads: its cell network (arrays, topology, settings) and every
    demand pattern."""
    import jax

    net = scenario.network
    leaves = jax.tree_util.tree_leaves((net, [scenario.demand(p) for p in scenario.demand_patterns]))
    topology = [getattr(net.topo, f.name) for f in dataclasses.fields(net.topo)]  # Topology compares by identity
    return [net.sim, *topology, *(np.asarray(x) for x in leaves)]


def _refuse_inert(data: dict, overrides: dict[str, Any], scenario, source: str) -> None:
    """A ``scenario.*`` field that edits the file but not what the model runs (e.g. a
    ``link_defaults`` value that every link sets itself) is refused: every trial would be equal."""
    from trafficjax.scenario.load import parse_scenario

    applied = _model_inputs(scenario)
    for name in overrides:
        others = {k: v for k, v in overrides.items() if k != name}
        without = patch_scenario(data, others)
        if without == patch_scenario(data, overrides):
            continue  # the file already holds this value
        try:
            before = _model_inputs(parse_scenario(without, source))
        except ScenarioError:
            continue  # the others alone are no valid scenario, so this field does matter
        same = len(before) == len(applied) and all(_equal(a, b) for a, b in zip(before, applied, strict=True))
        if same:
            raise ConfigError(
                f"{name}: changes nothing that {source} runs (another field takes precedence there, "
                "e.g. each link's own value over link_defaults); set the field that applies"
            )


def _equal(a, b) -> bool:
    return np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b


def scenario_args(args: dict[str, Any], folder: Path | None, *, refuse_inert: bool = False) -> dict[str, Any]:
    """``args`` with its ``scenario.*`` fields applied: the patched scenario is validated and, with
    a ``folder``, written there as ``scenario.yaml``, which the command then runs. With
    ``refuse_inert`` (when the sweep file is checked, not in every trial) a field that changes
    nothing the model runs is a ``ConfigError``."""
    from trafficjax.scenario.load import parse_scenario, read_scenario_data

    overrides = {k: v for k, v in args.items() if k.startswith(SCENARIO_PREFIX)}
    rest = {k: v for k, v in args.items() if not k.startswith(SCENARIO_PREFIX)}
    if not overrides:
        return rest
    if "scenario" not in rest:
        raise ConfigError("scenario.* fields need a scenario to patch: set args.scenario")
    data, source = read_scenario_data(rest["scenario"])
    patched = patch_scenario(data, overrides)
    scenario = parse_scenario(patched, f"{source} with {overrides}")
    if refuse_inert:
        _refuse_inert(data, overrides, scenario, source)
    data = patched
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "scenario.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
        rest["scenario"] = str(folder / "scenario.yaml")
    return rest


def parse_command(command: str, args: dict[str, Any], extra: list[str] = ()) -> argparse.Namespace:
    from trafficjax.cli import build_parser

    return build_parser().parse_args(command_argv(command, args) + list(extra))


def run_simulate(args: dict[str, Any], out: Path) -> dict[str, dict]:
    """``trafficjax simulate`` with these options; the measures over its seeds."""
    from trafficjax.commands.simulate import simulate_options

    return simulate_options(parse_command("simulate", args)).summary()


def run_train(args: dict[str, Any], out: Path, evaluate: dict[str, Any]) -> dict[str, dict]:
    """``trafficjax train --out OUT/policy`` (continuing its checkpoint on a retry), then
    ``trafficjax evaluate`` of that checkpoint: the policy's measures and ``<M>_change_pct``.

    Training runs the command line in a child process with this process's JAX device count:
    its save-on-SIGTERM handler needs a main thread, and Tune runs a trial in a thread of its own.
    """
    import jax

    from trafficjax.commands.evaluate import evaluate_policy
    from trafficjax.dqn.checkpoint import META_FILE

    policy = out / "policy"
    again = ["--resume"] if (policy / META_FILE).is_file() else ["--force"] if policy.exists() else []
    argv = command_argv("train", args) + ["--out", str(policy), *again]
    devices = f"--xla_force_host_platform_device_count={jax.local_device_count()}"
    env = {**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} {devices}".strip()}
    done = subprocess.run([sys.executable, "-m", "trafficjax.cli", *argv], env=env, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"trafficjax {' '.join(argv)} exited with status {done.returncode} (see log.txt)")
    ev = parse_command("evaluate", evaluate, [str(policy)])
    trained, base = evaluate_policy(policy, demand=ev.demand, seeds=ev.seeds, compliance=ev.compliance)
    measures = trained.summary()
    for name in CHANGE_MEASURES:
        b, p = base.measures[name].mean(), trained.measures[name].mean()
        measures[f"{name}_change_pct"] = {"mean": float(100 * (p - b) / b), "std": None, "values": []}
    return measures


def run_compare(args: dict[str, Any], out: Path) -> dict[str, dict]:
    """``trafficjax compare --out OUT`` with these options: measures as ``CONTROLLER/MEASURE``;
    the table (md/csv/json) goes to ``out``."""
    from trafficjax.commands.compare import compare_options

    comparison = compare_options(parse_command("compare", args, ["--out", str(out)]))
    comparison.table.write(out, "table1")
    return {f"{label}/{m}": stats for label, r in comparison.results.items() for m, stats in r.summary().items()}


def run_job(job: str, args: dict[str, Any], out: Path, evaluate: dict[str, Any] | None = None) -> dict[str, dict]:
    """Run one trial's job into ``out`` and return its measures."""
    out.mkdir(parents=True, exist_ok=True)
    args = scenario_args(args, out)
    if job == "train":
        return run_train(args, out, evaluate or {})
    return {"simulate": run_simulate, "compare": run_compare}[job](args, out)
