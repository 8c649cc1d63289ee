"""Run directories that cannot be clobbered: one writer at a time, no silent overwrite.

``open_run(out, resume=..., force=...)`` takes an exclusive lock on ``out`` (``fcntl.flock`` on
``out/.lock``, which holds the writer's process id) and checks what is there:

- a second writer gets "OUT is in use by process N";
- the lock of a dead process is stale: the kernel released it with the process, the next run
  takes it over (and says so);
- an existing run (a ``meta.json``) is refused unless ``resume`` (continue it) or ``force``
  (delete its checkpoint and start over) is given; ``resume`` without a run is refused too;
- temporary files of interrupted writes and unreferenced state files are removed.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
from pathlib import Path

from trafficjax.dqn import checkpoint
from trafficjax.errors import ConfigError

LOCK_FILE = ".lock"
OUTPUTS = ("history.json", "training_curve.png")  # written beside the checkpoint at the end of a run


def _holder(lock: Path) -> str:
    with contextlib.suppress(OSError, ValueError):
        return str(int(lock.read_text().split()[0]))
    return "unknown"


@contextlib.contextmanager
def locked(out: str | Path):
    """Hold the exclusive lock of run directory ``out`` for the ``with`` block."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lock = out / LOCK_FILE
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        holder = _holder(lock)
        raise ConfigError(f"{out} is in use by process {holder}; wait for it, or train into another --out") from None
    try:
        previous = os.read(fd, 64).decode(errors="replace").split()
        if previous and previous[0] != str(os.getpid()):
            print(f"{out}: took over the stale lock of process {previous[0]}, which is gone", file=sys.stderr)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield out
    finally:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)  # a clean exit leaves no holder behind
        os.close(fd)


def prepare(out: Path, *, resume: bool, force: bool) -> None:
    """Check (under the lock) that ``out`` may be written as asked; clear it with ``force``."""
    if resume and force:
        raise ConfigError("--resume and --force exclude each other: continue the run, or start it over")
    exists = (out / checkpoint.META_FILE).is_file()
    if resume and not exists:
        raise ConfigError(f"{out}: no checkpoint to resume ({checkpoint.META_FILE} missing); drop --resume")
    if exists and not (resume or force):
        raise ConfigError(
            f"{out} already holds a training run: --resume continues it, --force deletes it and starts over"
        )
    if force and exists:
        for path in [out / checkpoint.META_FILE, *out.glob(f"{checkpoint.STATE_PREFIX}*.msgpack")]:
            path.unlink()
        for name in OUTPUTS:
            (out / name).unlink(missing_ok=True)
    checkpoint.remove_stale(out)
