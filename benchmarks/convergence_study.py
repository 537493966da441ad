"""Convergence study behind the default integrator (docs/paper-notes.md, "Integration").

Halve the fixed step, or tighten the accuracy, and report max|z1| over
[5, t_final] and its relative change against the previous (coarser) run.

    python benchmarks/convergence_study.py [--t-final 20] [--json out.json]
"""

from __future__ import annotations

import argparse

from _common import paper, rel_change, run_once, scheme_config, write_rows

SEQUENCES = {
    "runge_kutta3, error control": [("runge_kutta3", 0.01, True, a)
                                    for a in (1e-2, 1e-3, 1e-4, 1e-5)],
    "runge_kutta3, fixed step": [("runge_kutta3", h, False, 1e-3)
                                 for h in (8e-4, 4e-4, 2e-4, 1e-4)],
    "runge_kutta2, fixed step": [("runge_kutta2", h, False, 1e-3)
                                 for h in (4e-4, 2e-4, 1e-4)],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    ap.add_argument("--only", default=None, help="run only the sequence with this name")
    args = ap.parse_args()
    base = paper()
    rows = []
    print(f"{'sequence':30s} {'step':>8s} {'accuracy':>8s} {'status':>10s} {'evals':>8s} "
          f"{'max|z1| [5,T]':>24s} {'change':>8s} {'settle<0.02':>16s} {'wall s':>7s}")
    for name, seq in SEQUENCES.items():
        if args.only and args.only != name:
            continue
        prev = None
        for scheme, h, ec, acc in seq:
            r = run_once(scheme_config(base, scheme, h, ec, acc, args.t_final))
            change = rel_change(prev, r["max_abs_z1"]) if prev is not None else None
            prev = r["max_abs_z1"]
            row = dict(sequence=name, scheme=scheme, step=h, error_control=ec, accuracy=acc,
                       change_vs_previous=change, **r)
            rows.append(row)
            z = "n/a" if r["max_abs_z1"] is None else \
                ", ".join(f"{x:.6f}" for x in r["max_abs_z1"])
            st = "n/a" if r["settle_002"] is None else \
                ", ".join("never" if x is None else f"{x:.3f}" for x in r["settle_002"])
            print(f"{name:30s} {h:8.0e} {acc if ec else float('nan'):8.0e} {r['status']:>10s} "
                  f"{r['evals']:8d} {z:>24s} "
                  f"{'' if change is None else f'{100 * change:7.2f}%':>8s} {st:>16s} "
                  f"{r['wall']:7.1f}", flush=True)
    if args.json:
        write_rows(args.json, rows)


if __name__ == "__main__":
    main()
