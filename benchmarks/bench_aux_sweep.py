"""The auxiliary sweep's accuracy above ||hbar|| = 1: time and error against the exact times.

Usage: python benchmarks/bench_aux_sweep.py [--configs paper,three_link] [--repeats 3]
    [--json docs/records/bench_aux_sweep.json]

For each shipped config, the sweep of ``verify`` (x0 = 1e-2 .. 1e6, 2 points per
decade) runs with the integrator's accuracy above ||hbar|| = 1 at 1e-6 (as below
it; the sweep before this change) and at 1e-4 (the default,
``aux_settling_time_drake(accuracy_above_1=...)``), side by side in one run.
Each scheme's wall time is the median of ``--repeats``; its error is the largest
``|t_drake / t_exact - 1|`` over all starts and over the starts with x0 >= 1.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from drake_fxt.config import load_config
from drake_fxt.verification.applicability import law_of
from drake_fxt.verification.sweeps import (
    _grid,
    aux_settling_time_drake,
    aux_settling_time_exact,
)

SCHEMES = {"uniform 1e-6": 1e-6, "1e-4 above 1 (default)": 1e-4}


def measure(config: str, repeats: int) -> dict:
    """One config: the exact times, then each scheme's median wall time and errors."""
    P = law_of(load_config(config))
    x0 = _grid((-2.0, 6.0), 2)
    exact = np.array([aux_settling_time_exact(P, x) for x in x0])
    out: dict = {"config": config, "joints": P.n, "starts": len(x0), "schemes": {}}
    for name, above in SCHEMES.items():
        walls, times = [], None
        for _ in range(repeats):
            start = time.perf_counter()
            times = np.array([aux_settling_time_drake(P, x, accuracy_above_1=above)
                              for x in x0])
            walls.append(time.perf_counter() - start)
        err = np.abs(times / exact - 1.0)
        out["schemes"][name] = {
            "accuracy_above_1": above, "wall_s": walls, "median_wall_s": statistics.median(walls),
            "max_rel_err": float(err.max()), "max_rel_err_x0_ge_1": float(err[x0 >= 1].max()),
            "largest_time_s": float(times.max())}
        print(f"{config}: {name:24s} median {statistics.median(walls):6.2f} s  "
              f"max |rel err| {err.max():.2e} (x0 >= 1: {err[x0 >= 1].max():.2e})  "
              f"largest {times.max():.4f} s", flush=True)
    a, b = (out["schemes"][k]["median_wall_s"] for k in SCHEMES)
    out["speedup"] = a / b
    print(f"{config}: speed-up {a / b:.2f}x (exact largest {exact.max():.4f} s)", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--configs", default="paper,three_link")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows = [measure(c, a.repeats) for c in a.configs.split(",")]
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"repeats": a.repeats, "rows": rows}, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
