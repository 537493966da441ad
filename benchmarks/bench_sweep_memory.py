"""Memory of ``drake-fxt sweep``'s processes over many cases, and the build time per case.

For the paper's case (its fused loop) and for ``three_link``, ``--cases`` short cases
(``--t-final`` s, random disturbance amplitudes) run through the sweep engine's tasks
(:func:`drake_fxt.sweep.engine._run_tasks`: each case in a case process of its worker,
replaced every ``--cases-per-process`` cases) on a LocalCluster of ``--workers``
single-threaded worker processes.  Reported, per configuration:

- each Dask worker process's resident memory (RSS, sampled every 10 cases) growth
  from its 50th case to its last;
- each case process's RSS growth from its first case to its last, and from its
  start (before its first case), and the same of its private memory (RSS without
  the pages it shares with the server it was forked from: its RSS from the start
  also counts the libraries' pages it maps again as it runs): the largest over all
  case processes;
- the median time of ``build_closed_loop`` per case and the median time per case.

For contrast, ``--baseline`` further cases of each configuration then run in the
worker processes themselves (``run_case`` as a task, as before the case processes),
and their growth per case is reported.  The machine's load average is recorded, since
these machines are shared.

Run: ``python benchmarks/bench_sweep_memory.py [--cases 500] [--baseline 100]``;
writes ``docs/records/sweep_memory.json`` and prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

SPEC = """base: {base}
overrides: {{scenario.t_final: {t_final}}}
random:
  count: {count}
  seed: {seed}
  params:
    scenario.disturbance_amplitude: {{uniform: [0.0, 1.0]}}
"""
#: The configurations: the shipped config and what it builds.
BASES = {"paper": "paper, fused loop", "three_link": "three_link, compiled loop"}
#: A worker's growth is counted from this case on.
FROM_CASE = 50
#: Sample the workers' RSS after every this many cases.
SAMPLE_EVERY = 10


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def cases_of(base: str, count: int, t_final: float, seed: int) -> list[Any]:
    from drake_fxt.sweep.spec import build_cases, load_spec

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"{base}.yaml"
        path.write_text(SPEC.format(base=base, t_final=t_final, count=count, seed=seed))
        return build_cases(load_spec(path))


def worker_growth(samples: list[tuple[dict[str, int], dict[str, float]]]) -> dict[str, Any]:
    """Per worker: RSS at its first sample with >= FROM_CASE cases and at the last; growth."""
    out = {}
    for w in samples[-1][1]:
        series = [(done.get(w, 0), rss[w]) for done, rss in samples if w in rss]
        late = [(n, r) for n, r in series if n >= FROM_CASE]
        first = late[0] if late else series[0]
        out[w] = {"cases": series[-1][0], "rss_from_mb": first[1], "from_case": first[0],
                  "rss_end_mb": series[-1][1], "growth_mb": series[-1][1] - first[1]}
    return out


def measure(client: Any, base: str, count: int, t_final: float, cases_per_process: int
            ) -> dict[str, Any]:
    import dask.distributed as dd

    from drake_fxt.sweep.caseproc import rss_mb
    from drake_fxt.sweep.engine import _run_tasks

    cases = cases_of(base, count, t_final, seed=1)
    records: list[dict[str, Any]] = []
    done_by: Counter[str] = Counter()
    samples: list[tuple[dict[str, int], dict[str, float]]] = [({}, client.run(rss_mb))]

    def done(case: Any, res: dict[str, Any] | None, err: BaseException | None) -> None:
        if err is not None:
            raise err
        p = res["process"]
        records.append({**p, "build_s": res["build_s"], "status": res["status"]})
        done_by[p["worker"]] += 1
        if len(records) % SAMPLE_EVERY == 0:
            samples.append((dict(done_by), client.run(rss_mb)))

    before, start = load(), time.perf_counter()
    _run_tasks(dd, client, cases, False, done, cases_per_process)
    wall = time.perf_counter() - start
    samples.append((dict(done_by), client.run(rss_mb)))
    procs: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        procs[r["pid"]].append(r)
    from_first = [rs[-1]["rss_mb"] - rs[0]["rss_mb"] for rs in procs.values()]
    from_start = [rs[-1]["rss_mb"] - rs[0]["rss_start_mb"] for rs in procs.values()]
    private_first = [rs[-1]["private_mb"] - rs[0]["private_mb"] for rs in procs.values()]
    private_start = [rs[-1]["private_mb"] - rs[0]["private_start_mb"] for rs in procs.values()]
    workers = worker_growth(samples)
    return {
        "config": BASES[base], "cases": len(records), "t_final": t_final,
        "statuses": dict(Counter(r["status"] for r in records)),
        "cases_per_process": cases_per_process, "wall_s": round(wall, 1),
        "load_before": before, "load_after": load(),
        "workers": workers,
        "worker_growth_max_mb": max(w["growth_mb"] for w in workers.values()),
        "case_processes": len(procs),
        "case_process_growth_from_first_case_max_mb": max(from_first),
        "case_process_growth_from_start_max_mb": max(from_start),
        "case_process_rss_max_mb": max(r["rss_mb"] for r in records),
        "case_process_private_growth_from_first_case_max_mb": max(private_first),
        "case_process_private_growth_from_start_max_mb": max(private_start),
        "case_process_private_max_mb": max(r["private_mb"] for r in records),
        "build_s_median": statistics.median(r["build_s"] for r in records),
        "case_s_median": statistics.median(r["seconds"] for r in records),
    }


def baseline(client: Any, base: str, count: int, t_final: float) -> dict[str, Any]:
    """``count`` cases as ``run_case`` tasks in the workers themselves: growth per case."""
    import dask.distributed as dd

    from drake_fxt.sweep.caseproc import rss_mb
    from drake_fxt.sweep.engine import installed_version, run_case

    cases = cases_of(base, count, t_final, seed=2)
    version = installed_version()
    warm = client.map(run_case, [c.config_text for c in cases[:4]], trajectories=False,
                      version=version, pure=False)
    dd.wait(warm)
    before = client.run(rss_mb)
    futures = client.map(run_case, [c.config_text for c in cases[4:]], trajectories=False,
                         version=version, pure=False)
    dd.wait(futures)
    after = client.run(rss_mb)
    growth = {w: after[w] - before[w] for w in before}
    return {"config": BASES[base], "cases": count - 4, "worker_growth_mb": growth,
            "growth_per_case_mb": sum(growth.values()) / (count - 4)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=500)
    ap.add_argument("--baseline", type=int, default=100)
    ap.add_argument("--t-final", type=float, default=0.05)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cases-per-process", type=int, default=None)
    ap.add_argument("--out", default="docs/records/sweep_memory.json")
    args = ap.parse_args()

    from dask.distributed import Client

    from drake_fxt.sweep.caseproc import CASES_PER_PROCESS
    from drake_fxt.sweep.engine import local_cluster

    n = CASES_PER_PROCESS if args.cases_per_process is None else args.cases_per_process
    rows, base_rows = [], []
    with local_cluster(args.workers) as cluster, Client(cluster) as client:
        for base in BASES:
            rows.append(measure(client, base, args.cases, args.t_final, n))
            print(json.dumps(rows[-1]), flush=True)
        if args.baseline > 4:
            for base in BASES:
                base_rows.append(baseline(client, base, args.baseline, args.t_final))
                print(json.dumps(base_rows[-1]), flush=True)
    record = {"workers": args.workers, "cpu_count": os.cpu_count(), "runs": rows,
              "in_worker_baseline": base_rows}
    Path(args.out).write_text(json.dumps(record, indent=1) + "\n")
    print("\n| config | cases | worker RSS growth from its 50th case (MB) | case processes "
          "| their RSS growth from 1st case / from start, max (MB) | their private memory "
          "growth from 1st case / from start, max (MB) | build median (s) "
          "| case median (s) | wall (s) | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        growth = ", ".join(f"{w['growth_mb']:.1f}" for w in r["workers"].values())
        print(f"| {r['config']} | {r['cases']} | {growth} | {r['case_processes']} "
              f"| {r['case_process_growth_from_first_case_max_mb']:.1f} / "
              f"{r['case_process_growth_from_start_max_mb']:.1f} "
              f"| {r['case_process_private_growth_from_first_case_max_mb']:.1f} / "
              f"{r['case_process_private_growth_from_start_max_mb']:.1f} "
              f"| {r['build_s_median']:.3f} "
              f"| {r['case_s_median']:.3f} | {r['wall_s']} "
              f"| {r['load_before']} -> {r['load_after']} |")
    for b in base_rows:
        print(f"\nin the workers themselves, {b['config']}: {b['growth_per_case_mb']:.2f} MB "
              f"per case over {b['cases']} cases")


if __name__ == "__main__":
    main()
