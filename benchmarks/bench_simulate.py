"""Wall time per simulated second and derivative evaluations, per integration scheme.

Each scheme runs the paper config ``--repeats`` times (default 3); the table
gives min / median / max wall time, derivative evaluations, and max|z1| over
[5, t_final] against the reference (the first row, the shipped default).
``--scipy`` adds a plain SciPy ``solve_ivp`` (RK45) integration of the same
equations (:func:`drake_fxt.reference.closed_loop_rhs`, which calls the same
math functions), sampled on the same log grid, and the ratio of every row's
median wall time to it.

    python benchmarks/bench_simulate.py [--t-final 20] [--repeats 3] [--scipy]
        [--only-default] [--json out.json]
"""

from __future__ import annotations

import argparse

from _common import median_runs, median_scipy, paper, rel_change, scheme_config, write_rows

SCHEMES = [
    # (label, scheme, max step, error control, accuracy)
    ("default: rk3 error-controlled 1e-3", "runge_kutta3", 0.01, True, 1e-3),
    ("rk3 fixed 4e-4", "runge_kutta3", 4e-4, False, 1e-3),
    ("rk3 fixed 2e-4", "runge_kutta3", 2e-4, False, 1e-3),
    ("rk2 fixed 2e-4", "runge_kutta2", 2e-4, False, 1e-3),
    ("rk5 error-controlled 1e-3", "runge_kutta5", 0.01, True, 1e-3),
    ("bogacki-shampine3 error-controlled 1e-3", "bogacki_shampine3", 0.01, True, 1e-3),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    ap.add_argument("--scipy", action="store_true", help="add the SciPy solve_ivp baseline")
    ap.add_argument("--scipy-rtol", type=float, default=1e-4)
    ap.add_argument("--only-default", action="store_true", help="time the default scheme only")
    args = ap.parse_args()
    base = paper()
    rows = []
    ref = None
    print(f"{'scheme':42s} {'status':>10s} {'wall min/med/max (s)':>22s} {'s per sim-s':>11s} "
          f"{'evals':>8s} {'max|z1| vs default':>18s}")
    for label, scheme, h, ec, acc in (SCHEMES[:1] if args.only_default else SCHEMES):
        r = median_runs(scheme_config(base, scheme, h, ec, acc, args.t_final), args.repeats)
        if ref is None:
            ref = r["max_abs_z1"]
        dev = rel_change(r["max_abs_z1"], ref)
        per = r["wall_median"] / r["t_end"] if r["t_end"] > 0 else float("nan")
        rows.append(dict(label=label, scheme=scheme, step=h, error_control=ec, accuracy=acc,
                         wall_per_sim_second=per, max_abs_z1_rel_dev=dev, **r))
        walls = f"{r['wall_min']:.1f}/{r['wall_median']:.1f}/{r['wall_max']:.1f}"
        print(f"{label:42s} {r['status']:>10s} {walls:>22s} {per:11.2f} {r['evals']:8d} "
              f"{'n/a' if dev is None else f'{100 * dev:.3f}%':>18s}", flush=True)
    if args.scipy:
        r = median_scipy(base, args.t_final, args.repeats, args.scipy_rtol)
        dev = rel_change(r["max_abs_z1"], ref)
        rows.append(dict(label=f"scipy solve_ivp RK45 rtol {args.scipy_rtol:g}", scheme="scipy",
                         wall_per_sim_second=r["wall_median"] / args.t_final,
                         max_abs_z1_rel_dev=dev, **r))
        print(f"{rows[-1]['label']:42s} {r['status']:>10s} "
              f"{r['wall_min']:.1f}/{r['wall_median']:.1f}/{r['wall_max']:.1f}".ljust(76)
              + f"{r['wall_median'] / args.t_final:11.2f} {r['evals']:8d} "
              f"{'n/a' if dev is None else f'{100 * dev:.3f}%':>18s}", flush=True)
        for row in rows:
            row["ratio_to_scipy"] = r["wall_median"] / row["wall_median"]
        print("speed-up against SciPy (median / median): " + ", ".join(
            f"{row['label']}: {row['ratio_to_scipy']:.2f}x" for row in rows))
    if args.json:
        write_rows(args.json, rows)


if __name__ == "__main__":
    main()
