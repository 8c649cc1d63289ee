"""The 15 network measures (``metrics.MEASURES``) from SUMO's tripinfo and summary outputs.

SUMO counts individual vehicles, as Vissim does, so stops and stopped delay are per vehicle here,
not the macroscopic proxies of ``trafficjax.metrics`` (docs/metrics.md):

- STOPSTOT = Σ ``waitingCount``: times a vehicle's speed fell below 0.1 m/s (SUMO's waiting
  threshold), DELAYSTOPTOT = Σ ``waitingTime``: time spent below it;
- DELAYTOT = Σ ``timeLoss``: time lost against the ideal speed, the lane's speed in force (limit
  included) times the vehicle's speed factor — Vissim's delay against the desired speed;
- VHT = Σ ``duration`` and DISTTOT = Σ ``routeLength`` over departed vehicles (those still driving
  at the end included: ``--tripinfo-output.write-unfinished``);
- VEHARR, VEHACT, DEMANDLATENT are the summary's ``arrived``, ``running``, ``waiting`` at the end and
  DELAYLATENT = Σ ``waiting``·Δt (vehicles due but not yet inserted wait at the origin);
- EMISSIONSCO2 is SUMO's own emission model (``CO2_abs`` of the emissions device, HBEFA by
  default) where the tripinfo carries it, normalised for latent demand as in docs/metrics.md.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def read_tripinfo(path: Path) -> dict[str, np.ndarray]:
    """Per-vehicle arrays of the departed vehicles' tripinfo fields (s, m, mg)."""
    cols: dict[str, list[float]] = {k: [] for k in ("duration", "routeLength", "timeLoss", "waitingTime")}
    cols |= {"waitingCount": [], "co2_mg": [], "arrived": []}
    for _, el in ET.iterparse(path):
        if el.tag != "tripinfo":
            continue
        if float(el.get("depart", -1)) < 0:  # never inserted: counted by the summary's waiting
            el.clear()
            continue
        for k in ("duration", "routeLength", "timeLoss", "waitingTime", "waitingCount"):
            cols[k].append(float(el.get(k, 0.0)))
        emissions = el.find("emissions")
        cols["co2_mg"].append(float(emissions.get("CO2_abs")) if emissions is not None else np.nan)
        cols["arrived"].append(float(float(el.get("arrival", -1)) >= 0))
        el.clear()
    return {k: np.asarray(v, np.float64) for k, v in cols.items()}


def read_summary(path: Path) -> dict[str, np.ndarray]:
    """Per-step arrays of the summary's time, loaded, inserted, running, waiting and arrived counts."""
    keys = ("time", "loaded", "inserted", "running", "waiting", "arrived")
    rows = [[float(el.get(k)) for k in keys] for el in ET.parse(path).getroot().iter("step")]
    table = np.asarray(rows, np.float64).reshape(-1, len(keys))
    return {k: table[:, i] for i, k in enumerate(keys)}


def measures_from_outputs(tripinfo: Path, summary: Path, step_length_s: float) -> dict[str, float]:
    """The measures of ``metrics.MEASURES`` (same names and units) from SUMO's output files."""
    trips, steps = read_tripinfo(tripinfo), read_summary(summary)
    arrived, running, waiting = (float(steps[k][-1]) for k in ("arrived", "running", "waiting"))
    served = max(arrived + running, 1e-9)
    vht = trips["duration"].sum() / 3600.0
    vkt = trips["routeLength"].sum() / 1000.0
    latent_vh = steps["waiting"].sum() * step_length_s / 3600.0
    delay_vh = trips["timeLoss"].sum() / 3600.0
    stop_vh = trips["waitingTime"].sum() / 3600.0
    stops = trips["waitingCount"].sum()
    co2_kg = trips["co2_mg"].sum() / 1e6 if trips["co2_mg"].size else 0.0
    values = {
        "VEHARR": arrived,
        "DISTTOT": vkt,
        "SPEEDAVG": vkt / max(vht, 1e-9),
        "STOPSAVG": stops / served,
        "STOPSTOT": stops,
        "DELAYAVG": delay_vh * 3600.0 / served,
        "DELAYSTOPAVG": stop_vh * 3600.0 / served,
        "DELAYTOT": delay_vh,
        "DELAYSTOPTOT": stop_vh,
        "DELAYLATENT": latent_vh,
        "DEMANDLATENT": waiting,
        "VEHACT": running,
        "TRAVTMAVG": vht * 3600.0 / served,
        "EMISSIONSCO2": co2_kg * (served + waiting) / served,
        "TTS": vht + latent_vh,
    }
    return {k: float(v) for k, v in values.items()}
