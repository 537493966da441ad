"""A small, documented gain search for each baseline (docs/baselines.md).

Each candidate runs the paper scenario (20 s, same plant, saturation,
disturbance and trajectory).  Score: the mean over joints of RMS |z1| on
[5, 20] s; a run that does not complete or leaves the envelope (16) is out.
Ties break on the smaller integral of ||u||^2.

    python benchmarks/tune_baselines.py [--json out.json] [--only KIND]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math

import numpy as np
from _common import paper, write_rows

from drake_fxt.compare import comparison_row, variant
from drake_fxt.config import with_kind
from drake_fxt.metrics import compute_metrics
from drake_fxt.run import simulate

GRIDS = {
    "computed_torque": [{"kp": [k, k], "kd": [2 * math.sqrt(k)] * 2}
                        for k in (25.0, 100.0, 400.0, 1600.0)],
    "pd_gravity": [{"kp": [kp, kp], "kd": [kd, kd]}
                   for kp, kd in itertools.product((100.0, 400.0, 1600.0), (20.0, 40.0, 80.0))],
    "smc_boundary_layer": [{"Lambda": [lam, lam], "K": [k, k], "boundary_layer": bl}
                           for lam, k, bl in itertools.product((5.0, 10.0, 20.0), (2.0, 10.0),
                                                               (0.01, 0.05))],
    "rbf_smc": [{"Lambda": [lam, lam], "Kv": [kv, kv], "Gamma": g}
                for lam, kv, g in itertools.product((2.0, 5.0), (10.0, 30.0), (1.0, 10.0))],
}


def score(row: dict) -> float:
    if row["status"] != "complete" or not row["envelope_held"]:
        return math.inf
    return float(np.mean([row["rms_z1_j1"], row["rms_z1_j2"]]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--only", default=None)
    args = ap.parse_args()
    base = paper()
    rows = []
    for kind, grid in GRIDS.items():
        if args.only and kind != args.only:
            continue
        best = None
        for gains in grid:
            cfg = variant(base, kind)
            cfg = with_kind(cfg, kind, dataclasses.replace(cfg.controller.params, **gains))
            res = simulate(cfg)
            row = comparison_row(kind, res, compute_metrics(res))
            sc = score(row)
            rows.append({"kind": kind, "gains": gains, "score": sc, **row})
            print(f"{kind:20s} {str(gains):60s} status={row['status']:10s} "
                  f"envelope={row['envelope_held']!s:5s} score={sc:.5g} "
                  f"int_u2={row['int_u2_dt']:.4g} wall={row['wall_time_s']:.1f}", flush=True)
            if best is None or (sc, row["int_u2_dt"]) < (best[0], best[1]):
                best = (sc, row["int_u2_dt"], gains)
        print(f"BEST {kind}: {best[2]} score={best[0]:.5g}", flush=True)
    if args.json:
        write_rows(args.json, rows)


if __name__ == "__main__":
    main()
