"""Hold a trial to the cores Ray gave it.

Ray counts CPUs but does not pin processes, and XLA's CPU runtime starts one thread per core it
may use, so a 1-CPU trial next to another spreads over both cores and the two slow each other
down. A trial worker therefore claims ``n`` cores of its machine, each by an exclusive lock on
a file (``<core>.lock`` in ``$TRAFFICJAX_CORE_LOCKS``, by default ``trafficjax-cores-<uid>``
in the temporary directory; the lock dies with the process), and restricts every thread of its
process to them (Linux ``sched_setaffinity``).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path

_held: dict[int, int] = {}  # core -> the open lock file's descriptor, for this process's life


def _lock_dir() -> Path:
    default = Path(tempfile.gettempdir()) / f"trafficjax-cores-{os.getuid()}"
    folder = Path(os.environ.get("TRAFFICJAX_CORE_LOCKS", default))
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    return folder


def claim_cores(n: int) -> tuple[int, ...] | None:
    """``n`` cores of this machine that no other trafficjax trial holds (the lowest free ones),
    held until this process ends; ``None`` when fewer than ``n`` are free (nothing is then held).
    A second call returns the cores already held."""
    if len(_held) >= n:
        return tuple(sorted(_held)[:n])
    folder = _lock_dir()
    for core in sorted(os.sched_getaffinity(0)):
        if len(_held) == n:
            break
        if core in _held:
            continue
        fd = os.open(folder / f"{core}.lock", os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _held[core] = fd
    if len(_held) < n:
        release_cores()
        return None
    return tuple(sorted(_held))


def release_cores() -> None:
    """Give back every core this process holds."""
    while _held:
        os.close(_held.popitem()[1])  # closing the descriptor drops its lock


def pin_process(cores: tuple[int, ...]) -> None:
    """Every thread of this process (and so every thread or child it starts) runs on ``cores``."""
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(ProcessLookupError):  # the thread ended meanwhile
            os.sched_setaffinity(int(tid), cores)
