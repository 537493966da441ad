"""Shared helpers of the benchmark scripts (not part of the package)."""

from __future__ import annotations

import dataclasses
import json
import statistics
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drake_fxt.config import Config, load_config
from drake_fxt.metrics import compute_metrics
from drake_fxt.run import simulate


def scheme_config(base: Config, scheme: str, step: float, error_control: bool,
                  accuracy: float, t_final: float) -> Config:
    cfg = dataclasses.replace(base)
    cfg.simulator = SimulatorConfig(integration_scheme=scheme, max_step_size=step,
                                    accuracy=accuracy, use_error_control=error_control)
    cfg.scenario = dataclasses.replace(base.scenario, t_final=t_final)
    return cfg


def run_once(cfg: Config) -> dict:
    start = time.perf_counter()
    res = simulate(cfg)
    wall = time.perf_counter() - start
    m = compute_metrics(res)
    return {"status": res.status, "wall": wall, "t_end": res.t_end,
            "evals": m["integrator"].get("num_derivative_evaluations"),
            "steps": m["integrator"].get("num_steps_taken"),
            "max_abs_z1": m["max_abs_z1_window"], "settle_002": m["settling_time"]["0.02"],
            "settle_005": m["settling_time"]["0.05"]}


def median_runs(cfg: Config, repeats: int) -> dict:
    runs = [run_once(cfg) for _ in range(repeats)]
    walls = [r["wall"] for r in runs]
    out = dict(runs[0])
    out.update(wall_min=min(walls), wall_median=statistics.median(walls), wall_max=max(walls))
    return out


def rel_change(a, b) -> float | None:
    if a is None or b is None:
        return None
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.abs(b)))


def write_rows(path: str, rows: list[dict]) -> None:
    with open(path, "w") as f:
        json.dump(rows, f, indent=2)


def paper() -> Config:
    return load_config()
