"""The run-folder layout of ``drake-fxt simulate``, as the README's table states it.

:func:`run_layout_problems` lists every way a folder departs from that table
(files, figures, manifest, npz keys and shapes, metrics keys, and the
identities z1 = q - q_d, u = clip(v, -u_max, u_max)); an empty list means the
layout holds.  It says nothing about whether the numbers are right: the tests
do.  Imported as ``_layout`` (pytest puts tests/ on the path).
"""

import json
from pathlib import Path

import numpy as np

#: Every run folder holds these (README, "What drake-fxt simulate writes").
FILES = ("trajectory.npz", "metrics.json", "config.yaml", "manifest.json", "diagram.svg",
         "block_diagram.svg")
#: The paper's Figs. 1-12, by file name.
FIGURES = ("fig01_q1.png", "fig02_q2.png", "fig03_z1_1.png", "fig04_z1_2.png",
           "fig05_S1_1.png", "fig06_S1_2.png", "fig07_s1.png", "fig08_s2.png",
           "fig09_u1.png", "fig10_u2.png", "fig11_hbar.png", "fig12_theta_hat.png")
#: npz keys every controller has: (N, n) per joint, (N,) scalars.
ALWAYS_PER_JOINT = ("q", "qdot", "q_des", "qdot_des", "qddot_des", "z1", "v", "u",
                    "sigma_joints")
ALWAYS_SCALAR = ("sigma",)
#: npz keys only some controllers have (absent otherwise, never zeros), under the README's names.
OPTIONAL_PER_JOINT = ("S1", "s", "hbar")
OPTIONAL_SCALAR = ("theta_hat", "tau_hat")
#: A controller's other signal outputs, stored under their port names as (N, port size):
#: kind -> {port name: size}.
PORT_SIGNALS = {"rbf_smc": {"weight_norm": 1}}
#: metrics.json keys (README, the metrics.json row).
METRICS = ("max_abs_z1_window", "rms_z1_window", "settling_time", "envelope_held",
           "envelope_first_exit_time", "saturated_fraction", "max_abs_v", "max_abs_u",
           "theta_hat_final", "tau_hat_final", "wall_time_s", "integrator")
STATUSES = ("complete", "incomplete", "failed")


def optional_signals(cfg) -> set[str]:
    """The optional npz keys a controller has (README, the trajectory.npz row; port names)."""
    c = cfg.controller
    if c.kind == "paper":
        ab = c.params.ablation
        return ({"S1", "s"} | ({"hbar"} if ab.auxiliary else set())
                | ({"theta_hat", "tau_hat"} if ab.adaptation else set()))
    readme = {"smc_boundary_layer": {"s"}, "rbf_smc": {"s", "theta_hat"}}.get(c.kind, set())
    return readme | set(PORT_SIGNALS.get(c.kind, {}))


def _npz_problems(d, n_t: int, n: int, cfg) -> list[str]:
    keys = set(d.files)
    signals = set(ALWAYS_PER_JOINT) | set(ALWAYS_SCALAR) | optional_signals(cfg)
    problems = [f"npz lacks {k}" for k in sorted(signals - keys)]
    problems += [f"npz has {k}, which this controller does not have"
                 for k in sorted((set(OPTIONAL_PER_JOINT) | set(OPTIONAL_SCALAR)) & keys - signals)]
    ports = PORT_SIGNALS.get(cfg.controller.kind, {})
    known = {"t", *ALWAYS_PER_JOINT, *ALWAYS_SCALAR, *OPTIONAL_PER_JOINT, *OPTIONAL_SCALAR,
             *ports}
    known |= {f"{k}_start" for k in known}
    problems += [f"npz has unknown key {k}" for k in sorted(keys - known)]
    if "t_start" in keys:  # the dense start: every signal again, at the integrator's steps
        problems += [f"npz lacks {k}_start" for k in sorted(signals & keys)
                     if f"{k}_start" not in keys]
        problems += [f"npz has {k} without {k[:-6]}" for k in sorted(keys - {"t_start"})
                     if k.endswith("_start") and k[:-6] not in keys]
    for suffix, rows in (("", n_t), ("_start", len(d["t_start"]) if "t_start" in keys else 0)):
        for k in ALWAYS_PER_JOINT + OPTIONAL_PER_JOINT:
            if k + suffix in keys and d[k + suffix].shape != (rows, n):
                problems.append(f"{k}{suffix} has shape {d[k + suffix].shape}, "
                                f"expected {(rows, n)}")
        for k in ALWAYS_SCALAR + OPTIONAL_SCALAR:
            if k + suffix in keys and d[k + suffix].shape != (rows,):
                problems.append(f"{k}{suffix} has shape {d[k + suffix].shape}, expected {(rows,)}")
        for k, size in ports.items():
            if k + suffix in keys and d[k + suffix].shape != (rows, size):
                problems.append(f"{k}{suffix} has shape {d[k + suffix].shape}, "
                                f"expected {(rows, size)}")
    return problems


def run_layout_problems(run_dir: str | Path) -> list[str]:
    """Every departure of ``run_dir`` from the README's run-folder layout."""
    from drake_fxt.config import load_config

    run = Path(run_dir)
    problems = [f"missing {f}" for f in FILES if not (run / f).is_file()]
    if problems:
        return problems
    cfg = load_config(run / "config.yaml")
    c = cfg.controller
    figs = sorted(p.name for p in run.glob("fig*.png"))
    full = c.kind == "paper" and all(getattr(c.params.ablation, k) for k in
                                     ("auxiliary", "prescribed_performance", "adaptation",
                                      "fixed_time_surface"))
    if full and figs != list(FIGURES):
        problems.append(f"the paper controller's figures are {figs}, expected {list(FIGURES)}")
    elif not figs or not set(figs) <= set(FIGURES):
        problems.append(f"figures {figs}: expected a non-empty subset of {list(FIGURES)}")

    man = json.loads((run / "manifest.json").read_text())
    if man.get("generator") != "drake-fxt" or man.get("content") != "run":
        problems.append(f"manifest generator/content {man.get('generator')!r}/"
                        f"{man.get('content')!r}, expected 'drake-fxt'/'run'")
    if man.get("status") not in STATUSES:
        problems.append(f"manifest status {man.get('status')!r}, expected one of {STATUSES}")
    present = {p.name for p in run.iterdir()}
    listed = set(man.get("files", []))
    problems += [f"{f} is in the folder but not in the manifest" for f in sorted(present - listed)]
    problems += [f"the manifest lists {f}, which is not in the folder"
                 for f in sorted(listed - present)]

    metrics = json.loads((run / "metrics.json").read_text())
    problems += [f"metrics.json lacks {k}" for k in METRICS if k not in metrics]
    if set(metrics.get("settling_time", {})) != {"0.05", "0.02"}:
        problems.append("metrics.json settling_time must have the thresholds 0.05 and 0.02")

    with np.load(run / "trajectory.npz") as d:
        t = d["t"] if "t" in d else None
        if t is None or t.ndim != 1 or len(t) == 0:
            return problems + ["npz t is missing, empty or not 1-D"]
        if len(t) > 1 and not np.allclose(np.diff(t), cfg.output.log_period, rtol=0,
                                          atol=1e-9):
            problems.append(f"npz t is not uniform at output.log_period = {cfg.output.log_period}")
        problems += _npz_problems(d, len(t), cfg.n, cfg)
        if not problems:
            err = float(np.max(np.abs(d["q"] - d["q_des"] - d["z1"])))
            if err > 1e-9:
                problems.append(f"z1 differs from q - q_des by {err:.3g}")
            lim = cfg.u_max()
            if np.any(np.abs(d["u"]) > lim):
                problems.append("|u| exceeds scenario.u_max")
            if not np.array_equal(d["u"], np.clip(d["v"], -lim, lim)):
                problems.append("u differs from clip(v, -u_max, u_max)")
    return problems
