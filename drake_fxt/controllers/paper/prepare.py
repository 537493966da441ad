"""Checks of ``controller.paper`` against the scenario, and what it resolves from the model.

The exponents follow Lemma 1 (odd, m > n, p < q); the RBF ranges of the
scaled form (14) are read off the model's joint limits where given as
``model``.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import logging

import numpy as np

from ...checks import ConfigError, number, require, vector
from ...describe import quote
from ...log_once import ONCE, once_filter
from ...math.rbf import rbf_sq_norm, resolve_input_ranges
from .. import Setting
from .law import control_params
from .params import RBF_FORMS, RBF_RANGE_KEYS, PaperParams

_LOG = logging.getLogger(__name__)
once_filter(_LOG)

#: The per-joint gains of the block (n positive values each).
GAINS = ("M0", "H1", "H2", "Lambda1", "Lambda2", "K1", "K2", "eta")


def _log_once(msg: str) -> None:
    """A ``logging`` warning, once per process (the logger's once-filter drops repeats)."""
    _LOG.warning(msg, extra={ONCE: msg})


def _odd(x: int) -> bool:
    return x % 2 == 1


def resolve_rbf_ranges(p: PaperParams, setting: Setting, where: str) -> PaperParams:
    """``p`` with the ``rbf`` ranges as n numbers: one value broadcast, ``model`` read.

    ``model`` (``[]``) is resolved only for the scaled form, which uses the
    ranges: the model's limits, an infinite one replaced by the paper's range
    (:func:`drake_fxt.math.rbf.resolve_input_ranges`, logged once).
    """
    r, n = dc.replace(p.rbf), setting.n
    for key in RBF_RANGE_KEYS:
        val = list(getattr(r, key))
        if len(val) not in (0, 1, n):
            raise ConfigError(f"{where}.rbf.{key}: {len(val)} values, but model {setting.label} "
                              f"has {n} controlled joints; give one value, {n} values or model")
        if len(val) == 1:
            setattr(r, key, val * n)
    if r.form == "scaled" and not all(len(getattr(r, k)) == n for k in RBF_RANGE_KEYS):
        lo, hi, vm, fallback = resolve_input_ranges(setting.position_lower,
                                                    setting.position_upper,
                                                    setting.velocity_upper)
        model = {"position_lower": lo, "position_upper": hi, "velocity_max": vm}
        taken = np.zeros(2 * n, bool)
        for key in RBF_RANGE_KEYS:
            if not getattr(r, key):
                setattr(r, key, [float(x) for x in model[key]])
                half = slice(n, 2 * n) if key == "velocity_max" else slice(0, n)
                taken[half] |= fallback[half]
        used = [f"{setting.joint_names[k % n]} {'velocity' if k >= n else 'position'}"
                for k in np.flatnonzero(taken)]
        if used:
            _log_once(f"{where}.rbf: model {setting.label} gives no finite limit for "
                      f"{', '.join(used)}; the scaled form keeps the paper's range [-1, 1] "
                      f"(rad, rad/s) for these inputs; set {where}.rbf.position_lower/"
                      f"position_upper/velocity_max to give them a range")
    return dc.replace(p, rbf=r)


def _check_rbf(p: PaperParams, n: int, label: str, where: str) -> None:
    """The form; n finite ranges where given or the scaled form needs them."""
    r = p.rbf
    require(r.form in RBF_FORMS, f"{where}.rbf.form",
            f"must be one of {', '.join(RBF_FORMS)}; got {quote(r.form)}")
    vals = {key: vector(r, f"{where}.rbf", key, n, positive=key == "velocity_max", model=label)
            for key in RBF_RANGE_KEYS if getattr(r, key)}
    if "position_lower" in vals and "position_upper" in vals:
        lo, hi = vals["position_lower"], vals["position_upper"]
        require(bool(np.all(lo < hi)), f"{where}.rbf.position_upper",
                f"must exceed position_lower joint by joint, got {quote(hi)} vs {quote(lo)}")


def check(p: PaperParams, n: int, label: str, where: str) -> None:
    """Shapes, ranges and Lemma 1's conditions of the block; raise :class:`ConfigError`."""
    for name in GAINS:
        vector(p, where, name, n, model=label)
    centres = np.asarray(p.rbf_centers, float)
    require(centres.ndim == 1 and centres.size >= 1 and bool(np.all(np.isfinite(centres))),
            f"{where}.rbf_centers", "expected a non-empty list of finite numbers")
    _check_rbf(p, n, label, where)
    for k in (1, 2, 3):
        m, nn, pp, q = (getattr(p, f"{x}{k}") for x in "mnpq")
        for x in "mnpq":
            val = getattr(p, f"{x}{k}")
            require(val > 0 and _odd(val), f"{where}.{x}{k}",
                    f"must be a positive odd integer (Lemma 1), got {quote(val)}")
        require(m > nn, f"{where}.m{k}", f"must exceed n{k} (Lemma 1: m > n), "
                f"got m{k}={m}, n{k}={nn}")
        require(pp < q, f"{where}.p{k}", f"must be less than q{k} (Lemma 1: p < q), "
                f"got p{k}={pp}, q{k}={q}")
    for name in ("mu", "kN", "kd", "r1", "r2", "r3", "r4"):
        number(getattr(p, name), f"{where}.{name}")
    for name in ("U", "sign_width"):
        number(getattr(p, name), f"{where}.{name}", strict=False)


def rbf_start_gain(p: PaperParams, q0: np.ndarray, qdot0: np.ndarray) -> float:
    """``max_i kN phi_i(Z0)^T phi_i(Z0)`` at the start ``Z0 = [q0; qdot0]`` (41)-(42)."""
    P = control_params(p)
    z0 = np.concatenate([np.asarray(q0, float), np.asarray(qdot0, float)])
    sq = rbf_sq_norm(z0, P.rbf_centers, P.eta, P.rbf_offset, P.rbf_half_range, P.rbf_factor_max)
    return float(P.kN * np.max(sq))


@functools.cache
def paper_start_gain() -> float:
    """:func:`rbf_start_gain` of the Section 4 defaults (a constant, computed once)."""
    return rbf_start_gain(PaperParams(), np.array([1.4, 0.8]), np.zeros(2))


def warn_rbf_start(p: PaperParams, setting: Setting, where: str) -> float | None:
    """Log a warning when the paper's form starts more than ten times stiffer than the paper.

    With ``rbf.form: paper`` and adaptation on, if :func:`rbf_start_gain`
    exceeds ten times the paper's (Section 4 at its q0), a ``logging``
    warning names the scaled form, once per process: phi^T phi grows like
    4.5^(2n).  Returns the ratio when it warned, else None.
    """
    if not p.ablation.adaptation or p.rbf.form != "paper":
        return None
    paper, here = paper_start_gain(), rbf_start_gain(p, setting.q0, setting.qdot0)
    ratio = here / paper
    if not ratio > 10.0:
        return None
    _log_once(f"{where}.rbf.form: paper on model {setting.label} ({setting.n} joints): "
              f"kN phi^T phi at the start is {here:.3g}, {ratio:.3g} times the paper's "
              f"{paper:.3g} (phi^T phi grows like 4.5^(2n)); the adaptive law (42) will be "
              f"stiff and the run may crawl. Set {where}.rbf.form: scaled (phi^T phi in "
              f"(0, 1] for any n; docs/paper-notes.md), or lower {where}.kN")
    return ratio


def prepare(p: PaperParams, setting: Setting, where: str) -> PaperParams:
    """The block checked against the scenario, its RBF ranges resolved (``prepare``)."""
    p = resolve_rbf_ranges(dc.replace(p, envelope=setting.envelope), setting, where)
    check(p, setting.n, setting.label, where)
    warn_rbf_start(p, setting, where)
    return p
