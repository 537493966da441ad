"""Does a faster fixed-step scheme keep the accuracy bar on the configs we ship?

``bench_simulate.py`` shows fixed-step schemes that beat the default on the
paper config.  This script runs each candidate on the paper config, its four
ablations and the ``--mismatch`` plant (the runs ``drake-fxt compare`` makes
with the same ``simulator`` block), and compares each with a converged run of
the same variant (fixed-step RK3 at 5e-5 s): the relative change of max|z1|
over [5, t_final] and the change of the settling times (|z1| < 0.02 and
0.05 rad), against issue 5's bar of 1 % and 0.01 s.

    python benchmarks/scheme_robustness.py [--t-final 20] \
        [--json docs/records/scheme_robustness.json]
"""

from __future__ import annotations

import argparse

from _common import paper, run_once, scheme_config, write_rows
from bench_simulate import accuracy, meets_bar

from drake_fxt.compare import variant, with_mismatch
from drake_fxt.controllers import get

#: (label, scheme, max step, error control, accuracy)
CANDIDATES = [
    ("rk3 error-controlled 1e-3 (default)", "runge_kutta3", 0.01, True, 1e-3),
    ("rk3 fixed 4e-4", "runge_kutta3", 4e-4, False, 1e-3),
    ("rk3 fixed 2.5e-4", "runge_kutta3", 2.5e-4, False, 1e-3),
    ("rk2 fixed 2.5e-4", "runge_kutta2", 2.5e-4, False, 1e-3),
    ("explicit euler fixed 1/6 ms", "explicit_euler", 1e-3 / 6, False, 1e-3),
    ("explicit euler fixed 2.5e-4", "explicit_euler", 2.5e-4, False, 1e-3),
]
CONVERGED = ("runge_kutta3", 5e-5, False, 1e-3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    base = paper()
    variants = {"paper": variant(base, "paper"),
                **{name: variant(base, name) for name in get(base.controller.kind).variants},
                "paper_mismatch": with_mismatch(base)}
    rows = []
    print(f"{'variant':34s} {'scheme':38s} {'max|z1| change':>15s} {'settling change':>16s} "
          f"{'bar':>4s} {'wall':>6s}")
    for vname, cfg in variants.items():
        conv = run_once(scheme_config(cfg, *CONVERGED, args.t_final))
        for label, scheme, h, ec, acc in CANDIDATES:
            r = run_once(scheme_config(cfg, scheme, h, ec, acc, args.t_final))
            dz, ds = accuracy(r, conv)
            ok = meets_bar(dz, ds)
            rows.append(dict(variant=vname, label=label, scheme=scheme, step=h, error_control=ec,
                             accuracy=acc, max_abs_z1_change=dz, settling_change=ds,
                             meets_bar=ok, wall=r["wall"], evals=r["evals"],
                             status=r["status"]))
            print(f"{vname:34s} {label:38s} "
                  f"{'—' if dz is None else f'{100 * dz:.3g} %':>15s} "
                  f"{'—' if ds is None else f'{ds:.3f} s':>16s} {'yes' if ok else 'no':>4s} "
                  f"{r['wall']:6.2f}", flush=True)
    print()
    for label, *_ in CANDIDATES:
        mine = [r for r in rows if r["label"] == label]
        bad = [r["variant"] for r in mine if not r["meets_bar"]]
        print(f"{label:38s} meets the bar on {len(mine) - len(bad)}/{len(mine)} variants"
              + (f" (not on {', '.join(bad)})" if bad else ""))
    if args.json:
        write_rows(args.json, rows)


if __name__ == "__main__":
    main()
