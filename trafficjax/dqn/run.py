"""Training driver with progress, checkpoints and a training curve (used by ``trafficjax train``).

Each episode is one jitted call (all parallel environments, every step and gradient update
inside); between calls the host only logs, draws the progress bar and saves checkpoints.
The run directory is locked and never overwritten by accident (``rundir``); SIGINT/SIGTERM
finish the current episode, save a checkpoint and raise ``Interrupted``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
import threading
import time
from pathlib import Path

import jax

from trafficjax.dqn import checkpoint, rundir
from trafficjax.dqn.config import LearnerConfig
from trafficjax.dqn.make import make_train
from trafficjax.errors import ConfigError, Interrupted
from trafficjax.fileio import write_json


@contextlib.contextmanager
def deferred_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block, the first SIGINT/SIGTERM only sets ``stop["signal"]`` (the loop checks it
    between episodes); a second one aborts at once (KeyboardInterrupt). Yields ``stop``.

    Python delivers signals to the main thread only, so elsewhere (training from a worker
    thread, e.g. a notebook's or a scheduler's) nothing is installed and the signals keep
    their usual effect."""
    stop: dict = {"signal": None}
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, _frame):
        if stop["signal"] is not None:
            raise KeyboardInterrupt
        stop["signal"] = signal.Signals(signum).name
        print(f"\n{stop['signal']}: finishing the current episode, then saving (again to abort now)", file=sys.stderr)

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def train_regime(
    config: LearnerConfig,
    out: str | Path,
    *,
    regime: str,
    seed: int = 0,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    checkpoint_every: int = 5,
) -> dict:
    """Train ``config`` into ``out`` (checkpoint, meta.json with history, training_curve.png).

    ``out`` must not hold a run unless ``resume`` (continue it) or ``force`` (start over); it is
    locked against other writers meanwhile. Raises ``Interrupted`` after saving on SIGINT/SIGTERM.
    """
    with deferred_signals() as stop, rundir.locked(out) as out:
        rundir.prepare(out, resume=resume, force=force)
        options = dict(regime=regime, seed=seed, resume=resume, progress=progress, every=checkpoint_every)
        return _train(config, out, stop, **options)


def _train(config: LearnerConfig, out: Path, stop: dict, *, regime, seed, resume, progress, every) -> dict:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    trainer = make_train(config)
    fp = checkpoint.fingerprint(
        trainer.env.default_params().net, config.env.speeds_kmh, trainer.env.n_features, config.env.model
    )
    history: list[dict] = []
    state = jax.jit(trainer.init)(jax.random.key(seed))
    if resume:
        meta = checkpoint.load_meta(out)
        checkpoint.check_fingerprint(meta, fp, str(out))
        if dataclasses.replace(meta["config"], episodes=config.episodes) != config:
            raise ConfigError(
                f"{out}: --resume needs the checkpoint's settings (only --episodes may grow): {meta['config']}"
            )
        if meta["episode"] >= config.episodes:
            raise ConfigError(
                f"{out}: the run already has {meta['episode']} episodes, nothing to train for --episodes "
                f"{config.episodes}; give --episodes above {meta['episode']} to continue it"
            )
        state = checkpoint.load_state(out, state, meta)
        history = meta["history"]
    run_episode = jax.jit(trainer.run_episode, donate_argnums=0)
    steps = trainer.steps_per_episode * config.num_envs
    columns = [
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
    ]
    save = lambda: checkpoint.save(out, state, config, fingerprint=fp, regime=regime, history=history)  # noqa: E731
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task(f"train {regime}", total=config.episodes, completed=len(history), status="compiling…")
        for episode in range(len(history), config.episodes):
            start = time.perf_counter()
            state, log = run_episode(state)
            log = {k: float(v) for k, v in dataclasses.asdict(log).items()}
            seconds = time.perf_counter() - start
            log.update(episode=episode, seconds=seconds, env_steps_per_s=steps / seconds)
            history.append(log)
            bar.update(
                task,
                advance=1,
                status=(
                    f"return {log['episode_return']:.1f}  ε {log['epsilon']:.2f}  loss {log['loss']:.3f}  "
                    f"VEHARR {log['vehicles_arrived']:.0f}  {log['env_steps_per_s']:,.0f} steps/s"
                ),
            )
            if stop["signal"]:
                save()
                bar.stop()
                print(f"interrupted at episode {len(history)} — continue with --resume", file=sys.stderr)
                raise Interrupted(f"{out}: {stop['signal']} at episode {len(history)}, checkpoint saved")
            if (episode + 1) % every == 0 or episode + 1 == config.episodes:
                save()
    plot_training_curve(history, out / "training_curve.png", title=f"{regime} on {config.env.scenario}")
    write_json(out / "history.json", history)
    return {"out": str(out), "history": history}


def plot_training_curve(history: list[dict], path: Path, *, title: str) -> Path:
    from trafficjax.plots import _pyplot, save_figure

    plt = _pyplot()
    episodes = [h["episode"] for h in history]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5), constrained_layout=True)
    axes[0].plot(episodes, [h["episode_return"] for h in history])
    axes[0].set(xlabel="episode", ylabel="mean episode return", title=title)
    axes[1].plot(episodes, [h["vehicles_arrived"] for h in history], color="tab:green")
    axes[1].set(xlabel="episode", ylabel="vehicles arrived (VEHARR)")
    return save_figure(fig, path)
