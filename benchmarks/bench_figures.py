"""How long the figures of the default paper run take, and what the dense start costs.

Runs the default 20 s paper run in this process, then times (median of ``--repeats``):

* the simulation with and without the densely sampled start (``dense_start``);
* ``write_figures`` drawing the 12 figures here (``workers=1``) and in two
  processes forked after the run (``workers=2``);
* the same two processes forked before the run (:class:`FigureWorkers`, as
  ``drake-fxt simulate`` does): the time from the end of the run to the last
  figure, and the run's own time beside it (the workers load matplotlib
  meanwhile).

The machine's load average is printed: these machines are shared.

    python benchmarks/bench_figures.py [--repeats 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from drake_fxt.config import load_config
from drake_fxt.figures import FigureWorkers, figure_plan, write_figures
from drake_fxt.run import simulate


def _median(xs: list[float]) -> dict[str, float]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cfg = load_config(None)
    load = [os.getloadavg()]
    sim_on, sim_off = [], []
    res = None
    for _ in range(args.repeats):
        res = simulate(cfg)
        sim_on.append(res.wall_time)
        sim_off.append(simulate(cfg, dense_start=0.0).wall_time)
    walls: dict[str, list[float]] = {"workers=1": [], "workers=2": []}
    after_run, run_with_workers = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            for key, workers in (("workers=1", 1), ("workers=2", 2)):
                start = time.perf_counter()
                write_figures(res, Path(tmp) / f"{key}-{k}", workers=workers)
                walls[key].append(time.perf_counter() - start)
            with FigureWorkers(cfg, 2) as pool:
                early = simulate(cfg)
                start = time.perf_counter()
                pool.submit(early, Path(tmp) / f"early-{k}").result()
                after_run.append(time.perf_counter() - start)
                run_with_workers.append(early.wall_time)
    load.append(os.getloadavg())
    out = {
        "simulation_s": {"dense_start 0.02 s": _median(sim_on),
                         "dense_start off": _median(sim_off)},
        "figures_s": {k: _median(v) for k, v in walls.items()},
        "workers_forked_before_the_run": {"end of run to last figure_s": _median(after_run),
                                          "the run itself_s": _median(run_with_workers)},
        "figures": len(figure_plan(res)),
        "repeats": args.repeats, "cpus": os.cpu_count(),
        "load_average_before_after": load,
    }
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
