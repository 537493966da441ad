"""How long the commands take as a user types them (issue 9's command-speed targets).

Each command runs as a fresh process, as from a shell, ``--repeats`` times; the
table gives the min / median / max wall time.  ``simulate`` is also divided by
the simulation alone, the ``wall_time_s`` its manifest records for the same
process (the ratio is taken per run, then the median).  The machine's load
average is printed beside the numbers, since these machines are shared.

    python benchmarks/bench_commands.py [--repeats 5] [--before DIR] [--json FILE] [--markdown FILE]

``--before DIR`` also times a checkout of an earlier commit (its C extension
built in place with ``python setup.py build_ext --inplace``), run as
``python -m drake_fxt.cli`` with ``PYTHONPATH=DIR``, alternating with this
checkout run by run, so both are measured side by side in one invocation.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _time(cmd: list[str], cwd: Path, env: dict | None = None) -> float:
    start = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True, env=env)
    wall = time.perf_counter() - start
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {r.returncode}:\n{r.stderr}")
    return wall


def _row(name: str, walls: list[float], **extra: object) -> dict:
    return {"command": name, "repeats": len(walls), "wall_min": min(walls),
            "wall_median": statistics.median(walls), "wall_max": max(walls), **extra}


def _versions(before: str | None) -> list[tuple[str, list[str], dict | None]]:
    here = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(here))
    out = [("", [sys.executable, "-m", "drake_fxt.cli"], env)]
    if before:
        out.append(("before: ", [sys.executable, "-m", "drake_fxt.cli"],
                    dict(os.environ, PYTHONPATH=str(Path(before).resolve()))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--before", default=None, metavar="DIR",
                    help="a checkout of an earlier commit to time in the same invocation")
    ap.add_argument("--json", default=None)
    ap.add_argument("--markdown", default=None)
    args = ap.parse_args()
    versions = _versions(args.before)
    load_before = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        rows.append(_row("python -c pass (interpreter)",
                         [_time([sys.executable, "-c", "pass"], cwd)
                          for _ in range(args.repeats)]))
        for sub in (["--help"], ["config"]):
            walls: dict[str, list[float]] = {tag: [] for tag, _, _ in versions}
            for _ in range(args.repeats):
                for tag, cmd, env in versions:
                    walls[tag].append(_time(cmd + sub, cwd, env))
            rows += [_row(f"{tag}drake-fxt " + " ".join(sub), w) for tag, w in walls.items()]
        walls = {tag: [] for tag, _, _ in versions}
        sims: dict[str, list[float]] = {tag: [] for tag, _, _ in versions}
        for k in range(args.repeats):
            for j, (tag, cmd, env) in enumerate(versions):
                out = cwd / f"sim{k}-{j}"
                walls[tag].append(_time(cmd + ["simulate", "--quiet", "--out", str(out)],
                                        cwd, env))
                man = json.loads((out / "manifest.json").read_text())
                sims[tag].append(float(man["wall_time_s"]))
        for tag, _, _ in versions:
            ratios = [w / s for w, s in zip(walls[tag], sims[tag], strict=True)]
            rows.append(_row(f"{tag}drake-fxt simulate --quiet (paper, 20 s)", walls[tag],
                             simulation_median=statistics.median(sims[tag]),
                             ratio_to_simulation_median=statistics.median(ratios),
                             ratio_to_simulation_min=min(ratios),
                             ratio_to_simulation_max=max(ratios)))
    meta = {"machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores",
            "python": platform.python_version(), "loadavg_before": load_before,
            "loadavg_after": os.getloadavg(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
    lines = [f"Machine: {meta['machine']}, Python {meta['python']}, {meta['date']}; "
             f"load average before {load_before[0]:.2f}, after {meta['loadavg_after'][0]:.2f}",
             "", "| command | wall min / median / max (s) | simulation alone, median (s) "
             "| command / simulation, median (min-max) |", "|---|---|---|---|"]
    for r in rows:
        sim = f"{r['simulation_median']:.3f}" if "simulation_median" in r else ""
        ratio = (f"{r['ratio_to_simulation_median']:.2f}x "
                 f"({r['ratio_to_simulation_min']:.2f}-{r['ratio_to_simulation_max']:.2f})"
                 if "simulation_median" in r else "")
        lines.append(f"| {r['command']} | {r['wall_min']:.3f} / {r['wall_median']:.3f} / "
                     f"{r['wall_max']:.3f} | {sim} | {ratio} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    if args.markdown:
        Path(args.markdown).write_text(text)


if __name__ == "__main__":
    main()
