"""Shared benchmark helpers: timing with medians, peak memory, machine description, workers.

Every measured item runs in its own Python process (``run_worker``), so its peak RSS and its
compile cache are its own and one item's garbage never slows the next. A worker prints one JSON
line on stdout; the parent collects it.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

RESULTS_DIR = Path(__file__).resolve().parent / "results"


def block(tree: Any) -> Any:
    """Wait for every array in ``tree`` (JAX dispatch is asynchronous)."""
    import jax

    return jax.block_until_ready(tree)


def time_jitted(
    fn: Callable, *args, reps: int = 5, min_total_s: float = 0.5, compiler_options: dict | None = None
) -> dict[str, Any]:
    """Time a jitted ``fn(*args)``: compile time (lower + compile) and the median of the calls.

    Compilation is timed separately through ``fn.lower(*args).compile()``; the compiled
    executable is warmed up once, then called at least ``reps`` times and until ``min_total_s``
    has passed (so sub-millisecond calls get enough samples), each blocked until ready. Wall
    and CPU seconds (all threads of the process) are both kept: on a shared machine wall time
    includes waiting for a core, CPU time does not. ``output`` is the warm-up call's result.
    """
    t0 = time.perf_counter()
    compiled = fn.lower(*args).compile(compiler_options=compiler_options)
    compile_s = time.perf_counter() - t0
    out = block(compiled(*args))  # warm-up: the first call allocates buffers
    times: list[float] = []
    cpu: list[float] = []
    while len(times) < reps or sum(times) < min_total_s:
        t0, c0 = time.perf_counter(), time.process_time()
        block(compiled(*args))
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    memory = compiled.memory_analysis()
    xla_bytes = None
    if memory is not None:
        xla_bytes = int(memory.argument_size_in_bytes + memory.output_size_in_bytes + memory.temp_size_in_bytes)
    return {
        "compile_s": compile_s,
        "times_s": times,
        "median_s": statistics.median(times),
        "cpu_s": cpu,
        "median_cpu_s": statistics.median(cpu),
        "xla_bytes": xla_bytes,
        "output": out,
    }


def bare_kernel(n_cells: int, batch: int, steps: int):
    """The roofline: ``steps`` elementwise updates of a (cells, batch) array in one ``lax.scan``.

    Each cell-update is a triangular-FD point queue, x ← x + k·(min(q_in, S(x)) − D(x)) with
    D = min(v·x, Q), S = min(Q, w·(J − x)) and per-cell parameters (about 8 flops, no neighbour
    exchange, no junctions, no measures): what any engine on arrays of this size pays at least.
    Returns ``(jitted_fn, args)``.
    """
    import jax
    import jax.numpy as jnp

    def run(x0, v, w, q, jam):
        def body(x, _):
            demand = jnp.minimum(v * x, q)
            supply = jnp.minimum(q, w * (jam - x))
            return x + 1e-3 * (jnp.minimum(0.5 * q, supply) - demand), None

        x, _ = jax.lax.scan(body, x0, None, length=steps)
        return x

    cells = jnp.linspace(1.0, 2.0, n_cells, dtype=jnp.float32)[:, None]
    args = (jnp.full((n_cells, batch), 10.0, jnp.float32), 100.0 * cells, 20.0 * cells, 2000.0 * cells, 180.0 * cells)
    return jax.jit(run), args


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MiB; Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def load_average() -> tuple[float, float, float]:
    return os.getloadavg()


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, Any]:
    """CPU, cores, OS and library versions for the results file."""
    import jax
    import numpy as np

    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "numpy": np.__version__,
        "backend": jax.default_backend(),
        "load_average": load_average(),
    }


def run_worker(script: Path, args: list[str], env: dict[str, str] | None = None, timeout_s: float = 1800) -> dict:
    """Run ``python script *args`` in a fresh process; return the JSON object on its last stdout line."""
    full_env = {**os.environ, **(env or {})}
    proc = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, env=full_env, timeout=timeout_s
    )
    if proc.returncode != 0:
        raise RuntimeError(f"worker {script.name} {' '.join(args)} failed:\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def emit(result: dict) -> None:
    """Worker side of ``run_worker``: add peak RSS and load, print one JSON line."""
    from trafficjax import fileio  # strict JSON: an undefined number is null

    result = {**result, "peak_rss_mb": peak_rss_mb(), "load_average": load_average()}
    print(fileio.dumps(result, indent=None), flush=True)


def write_json(path: Path, payload: dict) -> None:
    from trafficjax import fileio

    fileio.write_json(path, payload, indent=2)


def markdown_table(headers: list[str], rows: list[list[Any]]) -> str:
    """A GitHub Markdown table from header names and rows of already formatted cells."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
