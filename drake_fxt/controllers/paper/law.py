"""The paper's block as the NumPy :class:`~drake_fxt.math.control.ControlParams` of (41)-(43)."""

from __future__ import annotations

import dataclasses as dc
from typing import Any

import numpy as np

from ...checks import ConfigError
from ...math.control import ControlParams
from ...math.rbf import rbf_factor_max, scaled_input_map
from .params import RBF_RANGE_KEYS, PaperParams


def _rbf_params(p: PaperParams) -> dict[str, Any]:
    """The scaled form's input map and divisors (the paper's form: none)."""
    r = p.rbf
    if r.form != "scaled":
        return {}
    missing = [k for k in RBF_RANGE_KEYS if len(getattr(r, k)) != len(p.M0)]
    if missing:
        raise ConfigError(f"controller.paper.rbf.{missing[0]}: the scaled form needs one value "
                          f"per joint; model is resolved from the controller's plant "
                          f"(resolve_rbf_ranges) or when the config loads")
    offset, half = scaled_input_map(r.position_lower, r.position_upper, r.velocity_max)
    return {"rbf_offset": offset, "rbf_half_range": half,
            "rbf_factor_max": rbf_factor_max(p.rbf_centers, p.eta)}


def control_params(p: PaperParams) -> ControlParams:
    """The constants of (41)-(43) for ``p``, with its envelope (16)-(17).

    With ``ablation.fixed_time_surface`` off, the surface exponents m2, n2,
    p2, q2 are all 1, so (29)-(30) become the linear surface
    ``S2 + (Lambda1 + Lambda2) S1 - hbar``.
    """
    names = {f.name for f in dc.fields(ControlParams)}
    kw: dict[str, Any] = {}
    for source in (p, p.envelope):
        for f in dc.fields(source):
            if f.name in names:
                val = getattr(source, f.name)
                kw[f.name] = np.asarray(val, float) if isinstance(val, list) else val
    if not p.ablation.fixed_time_surface:
        kw.update(m2=1, n2=1, p2=1, q2=1)
    kw["prescribed_performance"] = p.ablation.prescribed_performance
    kw.update(_rbf_params(p))
    return ControlParams(**kw)
