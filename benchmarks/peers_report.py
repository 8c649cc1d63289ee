"""The peers benchmark's report (``benchmarks/run.py``): trafficjax / peer ratios pair by pair,
with the issues' targets, and the Markdown tables of results/peers.md."""

from __future__ import annotations

from collections.abc import Callable

from benchmarks import common

SYM_METANET = ("sym-metanet-loop", "sym-metanet-mapaccum", "sym-metanet-map")
CORRIDOR_ITEMS = ("trafficjax", "uxsim", "uxsim-cpp", "unsim", "numpy", "bare", "scaling")
GRADIENT_ITEMS = ("trafficjax-grad", "trafficjax-jvp", "unsim-grad", "unsim-jvp")
METANET_ITEMS = ("metanet", *SYM_METANET)
SUMO_ITEMS = ("sumo-raw", "sumo-loop", "sumo-ctm")
ITEMS = (*CORRIDOR_ITEMS, *GRADIENT_ITEMS, *METANET_ITEMS, "dqn", *SUMO_ITEMS)
TARGETS = {"uxsim-cpp": 150.0, "sym-metanet-mapaccum": 30.0}  # issue 8: trafficjax at batch >= 1024 / peer
UNSIM_TARGETS = {1: 2.0, 1024: 10.0, "grad": 2.0}  # issue 17: trafficjax / UNsim at these batches, gradient
MODES = {"grad": "reverse mode", "jvp": "forward mode"}
TTS_TOLERANCE = 0.02  # issue 17: trafficjax's corridor TTS within 2 % of UNsim's


def _pair(fast: dict, slow: dict, name: str, target: float | None = None) -> dict:
    """trafficjax row ``fast`` against peer row ``slow`` in episodes/s, with the issue's target where one applies."""
    out = {"pair": name, "ratio": fast["episodes_per_s"] / slow["episodes_per_s"]}
    if "episodes_per_cpu_s" in fast and "episodes_per_cpu_s" in slow:  # what a loaded machine distorts less
        out["cpu_ratio"] = fast["episodes_per_cpu_s"] / slow["episodes_per_cpu_s"]
    if target is None and slow["item"] in TARGETS and fast["batch"] >= 1024:
        target = TARGETS[slow["item"]]
    if target is not None:
        out.update(target=target, met=out["ratio"] >= target)
    return out


def _same_tts(ours: dict, peer: dict, name: str) -> dict:
    """trafficjax's TTS over the peer's, and whether it is within ``TTS_TOLERANCE``."""
    ratio = ours["measures"]["TTS"] / peer["measures"]["TTS"]
    return {"pair": name, "ratio": ratio, "tolerance": TTS_TOLERANCE, "met": abs(ratio - 1.0) <= TTS_TOLERANCE}


def ratios(rows: list[dict]) -> list[dict]:
    """trafficjax / peer, pair by pair: per episode against one-episode peers (UXsim, sym-metanet's
    loop and ``mapaccum``), at the same batch otherwise."""
    tj = {r["batch"]: r for r in rows if r["item"] == "trafficjax"}
    metanet = {r["batch"]: r for r in rows if r["item"] == "metanet"}
    out = []
    for peer in rows:
        if peer["item"] in ("uxsim", "uxsim-cpp"):
            out += [_pair(t, peer, f"trafficjax B={b} / {peer['item']}") for b, t in sorted(tj.items())]
        elif peer["item"] == "unsim" and peer["batch"] in tj:
            b = peer["batch"]
            out.append(_pair(tj[b], peer, f"trafficjax B={b} / unsim B={b}", UNSIM_TARGETS.get(b)))
            out.append(_same_tts(tj[b], peer, f"TTS: trafficjax / unsim B={b}"))
        elif peer["item"] in ("numpy", "bare") and peer["batch"] in tj:
            t = tj[peer["batch"]]
            key = "cell_updates_per_s"
            out.append({"pair": f"trafficjax / {peer['item']} B={peer['batch']}", "ratio": t[key] / peer[key]})
        elif peer["item"] in ("sym-metanet-loop", "sym-metanet-mapaccum"):
            out += [_pair(t, peer, f"trafficjax METANET B={b} / {peer['item']}") for b, t in sorted(metanet.items())]
        elif peer["item"] in ("sumo-raw", "sumo-loop"):
            ctm = sorted((r for r in rows if r["item"] == "sumo-ctm"), key=lambda r: r["batch"])
            out += [_pair(t, peer, f"trafficjax CTM B={t['batch']} / {peer['item']} ({t['scenario']})") for t in ctm]
        elif peer["item"] == "sym-metanet-map" and peer["batch"] in metanet:
            b = peer["batch"]
            out.append(_pair(metanet[b], peer, f"trafficjax METANET B={b} / sym-metanet-map B={b}"))
    return out + _derivative_pairs(rows)


def _derivative_pairs(rows: list[dict]) -> list[dict]:
    """trafficjax / UNsim on the TTS derivative, mode by mode, and each engine's faster mode
    against the other's (what a user who wants the derivative calls) when either was measured in both modes."""
    by_engine: dict[str, dict[str, dict]] = {"trafficjax": {}, "unsim": {}}
    for r in rows:
        if r["item"] in GRADIENT_ITEMS:
            engine, mode = r["item"].rsplit("-", 1)
            by_engine[engine][mode] = r
    ours, theirs = by_engine["trafficjax"], by_engine["unsim"]
    target = UNSIM_TARGETS["grad"]
    out = [
        _pair(ours[m], theirs[m], f"TTS derivative, {MODES[m]}: trafficjax / unsim", target)
        for m in ours
        if m in theirs
    ]
    if ours and theirs and len(ours) + len(theirs) > 2:
        fast, peer = (min(d.values(), key=lambda r: r["median_s"]) for d in (ours, theirs))
        name = f"TTS derivative, each one's faster mode: trafficjax ({fast['item']}) / unsim ({peer['item']})"
        out.append(_pair(fast, peer, name, target))
    return out


def _cell(r: dict, key: str, spec: str) -> str:
    return format(r[key], spec) if r.get(key) is not None else "–"


def _measure(r: dict, name: str, spec: str) -> str:
    return format(r["measures"][name], spec) if name in r.get("measures", {}) else "–"


def _table(columns: list[tuple[str, Callable[[dict], object]]]) -> Callable[[list[dict]], str]:
    """A Markdown table of rows, one (header, cell of a row) pair per column."""
    headers = [header for header, _ in columns]
    return lambda rows: common.markdown_table(headers, [[cell(r) for _, cell in columns] for r in rows])


def _measured(key: str, spec: str):
    return lambda r: _cell(r, key, spec)


def _reported(name: str, spec: str):
    return lambda r: _measure(r, name, spec)


_corridor_table = _table(
    [
        ("engine", lambda r: r["item"] + ("" if r.get("scale", 1) == 1 else f" ×{r['scale']}")),
        ("batch", lambda r: r["batch"]),
        ("cells", lambda r: r.get("cells", "–")),
        ("horizon (s)", lambda r: f"{r['horizon_s']:g}" if r.get("horizon_s") else "scenario's"),
        ("episodes/s", lambda r: _cell(r, "episodes_per_s", ",.1f" if r["episodes_per_s"] >= 10 else ".3g")),
        ("cell-updates/s", _measured("cell_updates_per_s", ".3g")),
        ("compile (s)", _measured("compile_s", ".1f")),
        ("peak RSS (MiB)", _measured("peak_rss_mb", ",.0f")),
        ("VEHARR", _reported("VEHARR", ".1f")),
        ("TTS (veh·h)", _reported("TTS", ".2f")),
    ]
)
_metanet_table = _table(
    [
        ("engine", lambda r: "trafficjax" if r["item"] == "metanet" else r["item"]),
        ("batch", lambda r: r["batch"]),
        ("segments", lambda r: r["cells"]),
        ("steps", lambda r: r["steps"]),
        ("episodes/s", _measured("episodes_per_s", ",.1f")),
        ("episodes per CPU-s", _measured("episodes_per_cpu_s", ",.1f")),
        ("compile or build (s)", _measured("compile_s", ".1f")),
        ("peak RSS (MiB)", _measured("peak_rss_mb", ",.0f")),
        ("TTS (veh·h)", _reported("TTS", ".3f")),
    ]
)
_gradient_table = _table(
    [
        ("engine", lambda r: r["item"].rsplit("-", 1)[0]),
        ("mode", lambda r: MODES[r["item"].rsplit("-", 1)[1]]),
        ("horizon (s)", lambda r: f"{r['horizon_s']:g}"),
        ("call (ms)", lambda r: f"{1e3 * r['median_s']:.2f}"),
        ("calls/s", _measured("episodes_per_s", ",.1f")),
        ("compile (s)", _measured("compile_s", ".1f")),
        ("peak RSS (MiB)", _measured("peak_rss_mb", ",.0f")),
        ("TTS (veh·h)", _reported("TTS", ".2f")),
        ("dTTS/d(demand scale) (veh·h)", _reported("dTTS_dscale", ".1f")),
    ]
)
_dqn_table = _table(
    [
        ("envs", lambda r: r["batch"]),
        ("updates/step", lambda r: r["updates_per_step"]),
        ("devices", lambda r: r["devices"]),
        ("compile (s)", _measured("compile_s", ".1f")),
        ("episode (s)", _measured("median_s", ".3f")),
        ("control steps/s", _measured("control_steps_per_s", ",.0f")),
        ("gradient steps/s", _measured("gradient_steps_per_s", ",.1f")),
        ("peak RSS (MiB)", _measured("peak_rss_mb", ",.0f")),
    ]
)


def _target(x: dict) -> str:
    verdict = "met" if x.get("met") else "missed"
    if "tolerance" in x:
        return f"within {100 * x['tolerance']:g} %: {verdict}"
    return f"≥ {x['target']:g}×: {verdict}" if "target" in x else ""


def markdown(payload: dict) -> str:
    m = payload["machine"]
    peers = " · ".join(f"{name} {version}" for name, version in m["peers"].items())
    lines = [
        f"trafficjax against peers · {m['cpu']}, {m['cores']} cores · {m['platform']} · Python {m['python']} · "
        f"JAX {m['jax']} · NumPy {m['numpy']}{' · ' + peers if peers else ''} · load average "
        f"{m['load_average'][0]:.1f} at the start, {payload['load_average_end'][0]:.1f} at the end",
    ]
    rows = payload["rows"]
    sections = [
        ("Corridor (CTM)", CORRIDOR_ITEMS, _corridor_table),
        ("Corridor: gradient of TTS with respect to a demand scale (batch 1)", GRADIENT_ITEMS, _gradient_table),
        ("METANET on hegyi2005 (no control)", METANET_ITEMS, _metanet_table),
        ("DQN training (bench_dqn.measure)", ("dqn",), _dqn_table),
        ("SUMO (libsumo) and trafficjax CTM on the exported merge_2to1 (no control)", SUMO_ITEMS, _corridor_table),
    ]
    for title, items, table in sections:
        selected = [r for r in rows if r["item"] in items]
        if selected:
            lines += ["", f"#### {title}", "", table(selected)]
    if payload["ratios"]:
        pairs = [
            [
                x["pair"],
                f"{x['ratio']:,.4g}×" if "tolerance" in x else f"{x['ratio']:,.3g}×",
                f"{x['cpu_ratio']:,.3g}×" if "cpu_ratio" in x else "",
                _target(x),
            ]
            for x in payload["ratios"]
        ]
        headers = ["pair", "ratio", "per CPU-second", "target (on the ratio)"]
        lines += ["", "#### Ratios", "", common.markdown_table(headers, pairs)]
    if payload["skipped"]:
        lines += ["", "Skipped (not installed): " + ", ".join(payload["skipped"])]
    return "\n".join(lines)
