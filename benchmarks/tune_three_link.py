"""Gain search of the shipped 3-link config, drake_fxt/configs/three_link.yaml.

Every candidate runs the scenario of ``three_link.yaml`` (the 3-link arm, its
effort limits through the Saturation block, tau_d = 0.3 sin t, the config's
sinusoid and q0) with the paper's controller in its exact form (eq. 14 RBF
term, exact sign), and only the searched gains replaced.

Objective: the fewest derivative evaluations E among the runs that are
feasible, i.e. that complete, stay inside the envelope (16), keep every
joint inside the URDF's position and velocity limits (3, 3.5, 4 rad/s) for
the whole run, and track: Z = max over joints of max |z1| on the window is
within ``TOL`` = 1e-3 rad, a third of the paper's own 2-link run (3.1e-3
rad on [5, 20] s).  Ties break on the smaller Z.  An infeasible run ranks
after every feasible one, by how far out it is: the larger of Z / TOL and
max |qdot_i| / limit_i.  The velocity limits are what bounds Lambda: max
|z1| falls like 1 / Lambda, so without them the cheapest run that tracks
has ever larger Lambda with ever smaller kN, and ever faster transients.
(A first search minimised E * Z; it kept rewarding stiffer surfaces at the
grid's edge.  docs/three_link.md.)

Search, in two stages; each searched gain has one value for all joints.
1. A full grid over kN x Lambda (Lambda1 = Lambda2), the two gains whose
   trade-off decides both cost and tracking, at kd = 1, K1 = K2 = 8 (the
   paper's) and M0 = diag M(q) at the trajectory's offset (the paper's M0
   belongs to its own arm), plus the paper's start point (kN = 5, kd = 15,
   Lambda = 5).
2. A coordinate search from the grid's best: one coordinate at a time over
   its values (``GRID``, in the order ``ORDER``), each keeping its best
   value; passes repeat until one changes nothing (at most ``MAX_PASSES``).
   (A coordinate search alone, from the paper's start, stayed at kN = 5:
   at Lambda = 5 no smaller kN tracks, and no single step reaches the cheap
   region of small kN with large Lambda.)
Screening runs last ``SCREEN_T`` = 2 s (window [1, 2] s).  The best
``N_FINAL`` screened candidates and the paper's start point are then run for
the config's 5 s (window [2, 5] s); the best of those by the same rule is
the choice.

Before the search the script checks the trajectory: q_d within the joints'
position limits and the torques gravity and inverse dynamics need along it
against the effort limits.

    python benchmarks/tune_three_link.py [--json docs/records/three_link.json] [--resume]
                                         [--no-paper-final]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import time

import numpy as np
import yaml
from _common import desired_path

from drake_fxt.config import Config, config_from_yaml_text
from drake_fxt.metrics import compute_metrics
from drake_fxt.names import configs_dir
from drake_fxt.plant.dynamics import ArmDynamics, model_plant
from drake_fxt.run import simulate

CONFIG = configs_dir() / "three_link.yaml"
SCREEN_T, SCREEN_WINDOW = 2.0, (1.0, 2.0)
FINAL_WINDOW_START = 2.0
#: Tracking tolerance of the objective: max |z1| on the window, every joint (rad).
TOL = 1e-3
#: The paper's Section 4 values of the searched gains (M0 as a scale of diag M(offset)).
START = {"kN": 5.0, "kd": 15.0, "Lambda": 5.0, "K": 8.0, "M0_scale": 1.0}
GRID = {
    "kN": (5.0, 1.0, 0.225, 0.05, 0.01),
    "kd": (15.0, 5.0, 1.0, 0.2),
    "Lambda": (3.0, 5.0, 10.0, 20.0, 30.0, 40.0),
    "K": (8.0, 20.0, 50.0),
    "M0_scale": (0.25, 0.5, 1.0, 2.0),
}
#: The fixed gains of stage 1 (kd: the paper's 15 makes small kN costly, see the record).
GRID_FIXED = {"kd": 1.0, "K": 8.0, "M0_scale": 1.0}
ORDER = ("kd", "K", "M0_scale", "kN", "Lambda")
#: Passes over ``ORDER``: the search stops after a pass that changes nothing, or after these.
MAX_PASSES = 3
#: How many screened candidates (besides the paper's start) get the full-length run.
N_FINAL = 3


def base_raw() -> dict:
    """The shipped config as a YAML mapping."""
    return yaml.safe_load(CONFIG.read_text())


def model_inertia_diagonal(raw: dict) -> np.ndarray:
    """diag M(q) at the trajectory's offset, to 2 significant digits (the M0 of scale 1)."""
    cfg = config_from_yaml_text(yaml.safe_dump(raw), base_dir=CONFIG.parent)
    dyn = ArmDynamics(*model_plant(cfg))
    d = np.diag(dyn.mass_matrix(cfg.scenario.q_desired.offset))
    return np.array([float(f"{x:.2g}") for x in d])


def candidate_config(raw: dict, cand: dict, m0_diag: np.ndarray, t_final: float) -> Config:
    """The shipped config with the candidate's gains and ``t_final``."""
    r = copy.deepcopy(raw)
    r["scenario"]["t_final"] = t_final
    c = r["controller"]
    c["kN"], c["kd"] = cand["kN"], cand["kd"]
    c["Lambda1"] = c["Lambda2"] = cand["Lambda"]
    c["K1"] = c["K2"] = cand["K"]
    c["M0"] = (cand["M0_scale"] * m0_diag).tolist()
    return config_from_yaml_text(yaml.safe_dump(r), source=f"candidate {cand}",
                                 base_dir=CONFIG.parent)


def path_check(raw: dict, t_end: float = 20.0, dt: float = 1e-3) -> dict:
    """q_d's range and the torques along it: max |G(q_d)|, max |M q_d'' + C q_d' + G|."""
    cfg = config_from_yaml_text(yaml.safe_dump(raw), base_dir=CONFIG.parent)
    path = desired_path(cfg, t_end, dt)
    arm = cfg.arm
    return {"t_range": [0.0, t_end], "q_min": path["q"].min(0).tolist(),
            "q_max": path["q"].max(0).tolist(),
            "position_lower": list(arm.position_lower),
            "position_upper": list(arm.position_upper),
            "max_abs_gravity": path["abs_gravity"].max(0).tolist(),
            "max_abs_inverse_dynamics": path["abs_torque"].max(0).tolist(),
            "u_max": cfg.u_max().tolist()}


def evaluate(raw: dict, cand: dict, m0_diag: np.ndarray, t_final: float,
             window: tuple[float, float]) -> dict:
    """Run one candidate; the row of the search table."""
    cfg = candidate_config(raw, cand, m0_diag, t_final)
    start = time.perf_counter()
    res = simulate(cfg)
    wall = time.perf_counter() - start
    m = compute_metrics(res)
    t, z1 = res.t, res.signals["z1"]
    win = (t >= window[0]) & (t <= window[1])
    ok = res.status == "complete" and m["envelope_held"]
    max_z1 = np.abs(z1[win]).max(axis=0).tolist() if ok and win.any() else None
    evals = m["integrator"].get("num_derivative_evaluations")
    worst = max(max_z1) if max_z1 is not None else math.inf
    arm = cfg.arm
    q, qdot = res.signals["q"], res.signals["qdot"]
    max_qdot = np.abs(qdot).max(axis=0)
    vel_ratio = float(np.max(max_qdot / np.asarray(arm.velocity_upper)))
    in_position = bool(np.all((q >= arm.position_lower) & (q <= arm.position_upper)))
    return {"candidate": dict(cand), "M0": cfg.controller.params.M0, "t_final": t_final,
            "window": list(window), "status": res.status, "t_end": res.t_end,
            "envelope_held": m["envelope_held"], "max_abs_z1": max_z1,
            "evals": evals, "steps": m["integrator"].get("num_steps_taken"),
            "worst_z1": worst, "tracks": worst <= TOL, "max_abs_qdot": max_qdot.tolist(),
            "velocity_ratio": vel_ratio, "within_limits": in_position and vel_ratio <= 1.0,
            "feasible": worst <= TOL and in_position and vel_ratio <= 1.0, "wall_s": wall,
            "us_per_eval": 1e6 * wall / evals if evals else None,
            "settling_time": m["settling_time"], "saturated_fraction": m["saturated_fraction"],
            "max_abs_v": m["max_abs_v"], "theta_hat_final": m["theta_hat_final"],
            "tau_hat_final": m["tau_hat_final"]}


def rank(row: dict) -> tuple:
    """The objective as a sort key: feasible runs first, by evaluations, then by Z."""
    if row["feasible"]:
        return (0, row["evals"], row["worst_z1"])
    return (1, max(row["worst_z1"] / TOL, row["velocity_ratio"]), row["evals"])


def _json_row(row: dict) -> dict:
    """``row`` for JSON: an infinite Z (a run that is out) becomes null."""
    return {**row, "worst_z1": row["worst_z1"] if math.isfinite(row["worst_z1"]) else None}


def _key(cand: dict) -> tuple:
    return tuple(cand[k] for k in START)


def _fmt(xs) -> str:
    return "—" if xs is None else ", ".join("never" if x is None else f"{x:.3g}" for x in xs)


def print_row(stage: str, row: dict) -> None:
    c = row["candidate"]
    print(f"{stage:6s} kN={c['kN']:<6g} kd={c['kd']:<5g} Lambda={c['Lambda']:<4g} "
          f"K={c['K']:<4g} M0x{c['M0_scale']:<4g} {row['status']:9s} "
          f"env={row['envelope_held']!s:5s} max|z1|={_fmt(row['max_abs_z1'])} "
          f"max|qdot|={_fmt(row['max_abs_qdot'])} evals={row['evals']} "
          f"feasible={row['feasible']!s:5s} wall={row['wall_s']:.1f}", flush=True)


def markdown(rows: list[dict], chosen: dict | None = None) -> str:
    """The rows as a Markdown table (docs/three_link.md)."""
    w = rows[0]["window"]
    head = (f"| kN | kd | Λ1 = Λ2 | K1 = K2 | M0 | status | envelope held | "
            f"max\\|z1\\| [{w[0]:g}, {w[1]:g}] j1, j2, j3 (rad) | max\\|q̇\\| (rad/s) | "
            f"feasible | evaluations | wall (s) |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        c = r["candidate"]
        mark = " **(chosen)**" if chosen is not None and _key(c) == _key(chosen) else ""
        lines.append(f"| {c['kN']:g} | {c['kd']:g} | {c['Lambda']:g} | {c['K']:g} | "
                     f"{c['M0_scale']:g} × diag M{mark} | {r['status']} | "
                     f"{'yes' if r['envelope_held'] else 'no'} | {_fmt(r['max_abs_z1'])} | "
                     f"{_fmt(r['max_abs_qdot'])} | {'yes' if r['feasible'] else 'no'} | "
                     f"{r['evals']} | {r['wall_s']:.1f} |")
    return "\n".join(lines)


def _why_out(row: dict) -> str:
    """What makes a row infeasible ('' if feasible)."""
    out = []
    if not row["tracks"]:
        out.append("z1")
    if not row["within_limits"]:
        out.append("q̇")
    return ", ".join(out)


def grid_markdown(screened: dict[tuple, dict]) -> str:
    """Stage 1 as a kN x Lambda table: evaluations, max |z1| and what is out."""
    lams = GRID["Lambda"]
    lines = ["| kN \\ Λ | " + " | ".join(f"{lam:g}" for lam in lams) + " |",
             "|" + "---|" * (len(lams) + 1)]
    for kn in GRID["kN"]:
        cells = []
        for lam in lams:
            r = screened[_key({**START, **GRID_FIXED, "kN": kn, "Lambda": lam})]
            why = _why_out(r)
            z = "—" if not math.isfinite(r["worst_z1"]) else f"{r['worst_z1']:.3g}"
            cells.append(f"{r['evals'] / 1000:.0f} k, {z}" + (f" (out: {why})" if why else ""))
        lines.append(f"| {kn:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def final_markdown(rows: list[dict], chosen: dict) -> str:
    """The full-length rows with their run metrics as a Markdown table."""
    w = rows[0]["window"]
    lines = [f"| kN | kd | Λ1 = Λ2 | K1 = K2 | M0 | max\\|z1\\| [{w[0]:g}, {w[1]:g}] (rad) | "
             f"settle < 0.02 rad (s) | saturated fraction | max\\|v\\| (N m) | "
             f"max\\|q̇\\| (rad/s) | evaluations | wall (s) | µs / evaluation |",
             "|" + "---|" * 13]
    for r in rows:
        c = r["candidate"]
        mark = " **(chosen)**" if _key(c) == _key(chosen) else ""
        lines.append(f"| {c['kN']:g} | {c['kd']:g} | {c['Lambda']:g} | {c['K']:g} | "
                     f"{c['M0_scale']:g} × diag M{mark} | {_fmt(r['max_abs_z1'])} | "
                     f"{_fmt(r['settling_time']['0.02'])} | {_fmt(r['saturated_fraction'])} | "
                     f"{_fmt(r['max_abs_v'])} | {_fmt(r['max_abs_qdot'])} | {r['evals']} | "
                     f"{r['wall_s']:.1f} | "
                     f"{r['us_per_eval']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None,
                    help="write every row here (docs/records/three_link.json)")
    ap.add_argument("--resume", action="store_true",
                    help="reuse the screening rows already in --json (written after each run; "
                         "valid only while the scenario of three_link.yaml is unchanged)")
    ap.add_argument("--no-paper-final", action="store_true",
                    help="skip the full-length run at the paper's gains (minutes)")
    args = ap.parse_args()
    raw = base_raw()
    final_t = float(raw["scenario"]["t_final"])
    path = path_check(raw)
    print("path:", json.dumps(path), flush=True)
    m0_diag = model_inertia_diagonal(raw)
    print("diag M(offset), 2 digits:", m0_diag.tolist(), flush=True)

    screened: dict[tuple, dict] = {}
    if args.resume and args.json:
        with open(args.json) as f:
            for row in json.load(f)["screen"]:
                row["worst_z1"] = math.inf if row["worst_z1"] is None else row["worst_z1"]
                screened[_key(row["candidate"])] = row

    def screen(cand: dict) -> dict:
        k = _key(cand)
        if k not in screened:
            screened[k] = evaluate(raw, cand, m0_diag, SCREEN_T, SCREEN_WINDOW)
            if args.json:  # progress, for --resume
                with open(args.json, "w") as f:
                    json.dump({"screen": [_json_row(r) for r in screened.values()]}, f)
        print_row("screen", screened[k])
        return screened[k]

    screen(START)
    for kn in GRID["kN"]:
        for lam in GRID["Lambda"]:
            screen({**START, **GRID_FIXED, "kN": kn, "Lambda": lam})
    best = dict(min(screened.values(), key=rank)["candidate"])
    print(f"grid best: {best}", flush=True)
    for n_pass in range(1, MAX_PASSES + 1):
        before = dict(best)
        for coord in ORDER:
            for value in GRID[coord]:
                cand = {**best, coord: value}
                if rank(screen(cand)) < rank(screened[_key(best)]):
                    best = cand
            print(f"pass {n_pass}, after {coord}: {best}", flush=True)
        if best == before:
            break

    ranked = sorted(screened.values(), key=rank)
    finals_c = [r["candidate"] for r in ranked[:N_FINAL] if r["feasible"]]
    if not args.no_paper_final and _key(START) not in {_key(c) for c in finals_c}:
        finals_c.append(dict(START))
    window = (FINAL_WINDOW_START, final_t)
    finals = []
    for cand in finals_c:
        finals.append(evaluate(raw, cand, m0_diag, final_t, window))
        print_row("final", finals[-1])
    chosen = min(finals, key=rank)["candidate"]

    shipped = candidate_config(raw, chosen, m0_diag, final_t).controller
    cur = config_from_yaml_text(CONFIG.read_text(), base_dir=CONFIG.parent).controller
    same = all(getattr(shipped, k) == getattr(cur, k)
               for k in ("kN", "kd", "Lambda1", "Lambda2", "K1", "K2", "M0"))
    print(f"CHOSEN {chosen}; M0 = {shipped.M0}; three_link.yaml has these gains: {same}")
    print(f"\nStage 1 ({SCREEN_T:g} s; evaluations, max |z1| on the window):\n"
          + grid_markdown(screened))
    print(f"\nScreening ({SCREEN_T:g} s):\n" + markdown(list(screened.values()), chosen))
    print(f"\nFull length ({final_t:g} s):\n" + markdown(finals, chosen))
    print("\n" + final_markdown(finals, chosen))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"objective": "fewest derivative evaluations among the runs that "
                                    "complete inside (16) and the joint position and velocity "
                                    "limits with max_j max|z1_j| on the window "
                                    f"<= {TOL:g} rad; ties: smaller max|z1|",
                       "start": START, "grid": GRID, "grid_fixed": GRID_FIXED, "order": ORDER,
                       "max_passes": MAX_PASSES, "tol": TOL,
                       "m0_diag": m0_diag.tolist(),
                       "path": path, "screen": [_json_row(r) for r in screened.values()],
                       "final": [_json_row(r) for r in finals],
                       "chosen": chosen, "config_matches": same}, f, indent=2)


if __name__ == "__main__":
    main()
