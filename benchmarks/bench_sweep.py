"""Speed of ``drake-fxt sweep``: cases per minute with 1 and 2 workers, and the overhead per case.

The same N configs (the paper case, 20 s by default, with random disturbance
amplitudes) are run

- ``sequential``: one after another in this process, without the sweep
  machinery: ``config_from_yaml_text``, ``build_closed_loop``, ``simulate``,
  ``compute_metrics`` (what a worker does for a case);
- ``sweep, 1 worker`` and ``sweep, 2 workers``: ``run_sweep`` into a new folder
  through a LocalCluster of single-threaded worker processes, without the plots.
  The cluster is started and its workers have imported drake-fxt before the
  clock starts (that fixed cost per sweep is reported on its own); the clock
  covers everything else: validating every case, the feasibility column, the
  tasks, writing every case folder and sweep.csv after each case.

Each is measured ``--repeats`` times, interleaved, and the medians are reported
with the machine's load average before and after each measurement, since these
machines are shared.  The overhead per case is (sweep with 1 worker -
sequential) / N, also as a fraction of the sequential time per case.

Run: ``python benchmarks/bench_sweep.py [--cases 16] [--t-final 20] [--repeats 3]``;
writes ``docs/records/bench_sweep.json`` and prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

SPEC = """base: paper
overrides: {{scenario.t_final: {t_final}}}
random:
  count: {count}
  seed: 1
  params:
    scenario.disturbance_amplitude: {{uniform: [0.0, 1.0]}}
"""


def cold() -> None:
    """Forget the feasibility column's cache, so each sweep computes it as a new process would."""
    from drake_fxt.sweep.feasibility import _peak_gravity

    _peak_gravity.cache_clear()


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def warm() -> None:
    """Import what a case needs (run on each worker before the clock starts)."""
    import drake_fxt.metrics  # noqa: F401
    import drake_fxt.outputs  # noqa: F401
    import drake_fxt.sweep.engine  # noqa: F401


def sequential(texts: list[str]) -> float:
    from drake_fxt.config import config_from_yaml_text
    from drake_fxt.metrics import compute_metrics
    from drake_fxt.outputs import build_closed_loop
    from drake_fxt.run import simulate

    start = time.perf_counter()
    for text in texts:
        cfg = config_from_yaml_text(text)
        res = simulate(cfg, loop=build_closed_loop(cfg))
        compute_metrics(res)
    return time.perf_counter() - start


def swept(spec: Path, workers: int, root: Path) -> tuple[float, float]:
    """(seconds of run_sweep, seconds to start the cluster and warm its workers)."""
    from dask.distributed import Client

    from drake_fxt.sweep.engine import local_cluster, run_sweep

    t0 = time.perf_counter()
    cluster = local_cluster(workers)  # the cluster drake-fxt sweep starts
    client = Client(cluster)
    client.run(warm)
    startup = time.perf_counter() - t0
    try:
        out = Path(tempfile.mkdtemp(dir=root)) / "sweep"
        cold()
        t0 = time.perf_counter()
        summary = run_sweep(spec, out, client=client, progress=False, plots=False)
        wall = time.perf_counter() - t0
        assert summary.ran == summary.cases and summary.errors == 0, summary
    finally:
        client.close()
        cluster.close()
    return wall, startup


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=16)
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("docs/records/bench_sweep.json"))
    args = ap.parse_args()

    from drake_fxt.sweep.engine import _prepare
    from drake_fxt.sweep.spec import load_spec

    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    spec_path = root / "bench.yaml"
    spec_path.write_text(SPEC.format(t_final=args.t_final, count=args.cases))
    spec = load_spec(spec_path)
    warm()
    cases, _ = _prepare(spec, False)
    texts = [c.config_text for c in cases]
    sequential(texts[:1])  # warm this process
    runs: dict[str, list[dict]] = {"sequential": [], "sweep_1_worker": [], "sweep_2_workers": [],
                                   "prepare": []}
    for r in range(args.repeats):
        before = load()
        cold()
        t0 = time.perf_counter()
        _prepare(load_spec(spec_path), False)
        runs["prepare"].append({"wall": time.perf_counter() - t0, "load": [before, load()]})
        before = load()
        runs["sequential"].append({"wall": sequential(texts), "load": [before, load()]})
        for w, key in ((1, "sweep_1_worker"), (2, "sweep_2_workers")):
            before = load()
            wall, startup = swept(spec_path, w, root)
            runs[key].append({"wall": wall, "startup": startup, "load": [before, load()]})
        print(f"repeat {r + 1}: " + ", ".join(f"{k} {v[-1]['wall']:.2f} s"
                                             for k, v in runs.items()), flush=True)
    n = args.cases
    med = {k: statistics.median(x["wall"] for x in v) for k, v in runs.items()}
    startup = {k: statistics.median(x["startup"] for x in runs[k])
               for k in ("sweep_1_worker", "sweep_2_workers")}
    per_case = med["sequential"] / n
    overhead = (med["sweep_1_worker"] - med["sequential"]) / n
    result = {
        "cases": n, "t_final": args.t_final, "repeats": args.repeats, "cpu_count": os.cpu_count(),
        "median_wall_s": med, "cluster_startup_s": startup,
        "cases_per_minute": {k: 60 * n / med[k] for k in
                             ("sequential", "sweep_1_worker", "sweep_2_workers")},
        "sequential_s_per_case": per_case,
        "overhead_s_per_case": overhead, "overhead_fraction": overhead / per_case,
        "prepare_s_per_case": med["prepare"] / n,
        "speedup_1_to_2_workers": med["sweep_1_worker"] / med["sweep_2_workers"],
        "runs": runs,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    loads = [x["load"] for v in runs.values() for x in v]
    print(f"\n{n} cases of {args.t_final:g} s, medians of {args.repeats}; load average "
          f"(1, 5, 15 min) ranged {min(ld[0][0] for ld in loads):.2f}-"
          f"{max(ld[1][0] for ld in loads):.2f} (1 min) on {os.cpu_count()} cores\n")
    print("| run | median wall (s) | cases per minute |")
    print("|---|---|---|")
    for k in ("sequential", "sweep_1_worker", "sweep_2_workers"):
        print(f"| {k} | {med[k]:.2f} | {result['cases_per_minute'][k]:.1f} |")
    print(f"\noverhead per case (1 worker vs sequential): {overhead * 1e3:.0f} ms = "
          f"{100 * overhead / per_case:.1f} % of {per_case:.3f} s; of which validation and "
          f"feasibility {1e3 * med['prepare'] / n:.0f} ms")
    print(f"speed-up 1 -> 2 workers: {result['speedup_1_to_2_workers']:.2f}x")
    print(f"cluster start and warm-up (not in the walls): 1 worker {startup['sweep_1_worker']:.1f}"
          f" s, 2 workers {startup['sweep_2_workers']:.1f} s")
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
