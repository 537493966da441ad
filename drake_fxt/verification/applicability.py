"""When a check applies to a run or a config, and why not otherwise.

A check does not apply when a signal it reads is absent from the run, or when
the run is not the system its theorem is about; :func:`why_not` returns the
reason as the report prints it after "not applicable: ".
"""

from __future__ import annotations

from collections.abc import Collection, Iterable

from ..config import Config, with_kind
from ..controllers import REGISTRY, law_params
from ..math.control import ControlParams

#: The ablation switches each theorem needs on: Theorem 1 is about the auxiliary
#: system (24); Theorem 2 about the transformed error (20) on the fixed-time
#: surface (29); Theorem 3 about the whole closed loop.
THEOREM1 = ("auxiliary",)
THEOREM2 = ("prescribed_performance", "fixed_time_surface")
THEOREM3 = ("auxiliary", "prescribed_performance", "adaptation", "fixed_time_surface")


def why_not(cfg: Config, present: Collection[str] | None = None, signals: Iterable[str] = (),
            *, ablations: Iterable[str] = (), paper_run: bool = False) -> str | None:
    """The reason a check does not apply, or None if it does.

    Parameters
    ----------
    cfg : Config
        The run's (or the checked) configuration.
    present : collection of str, optional
        The signals the run has (``RunResult.signals``); None for a check that
        reads no run.
    signals : iterable of str
        The signals the check reads.
    ablations : iterable of str
        The ``controller.paper.ablation`` switches that must be on.
    paper_run : bool
        The run must be of the paper controller (``controller.kind`` paper).

    Returns
    -------
    str or None
        Absent signals first ("hbar, theta_hat absent"), then the config field
        that rules the check out.
    """
    if present is not None:
        missing = [k for k in signals if k not in present]
        if missing:
            outputs = [_PORT_OF.get(k, k) for k in missing if k not in DERIVED]
            derived = [k for k in missing if k in DERIVED]
            parts = ([f"no {', '.join(outputs)} output"] if outputs else []) + \
                [f"no {DERIVED[k]}" for k in derived]
            return "the controller has " + " and ".join(parts)
    c = cfg.controller
    if paper_run and REGISTRY.get(c.kind).law is None:
        return (f"controller.kind is {c.kind!r}, which does not implement the paper's law "
                f"(41)-(43)")
    switches = getattr(law_config(cfg).controller.params, "ablation", None)
    off = [a for a in ablations if switches is not None and not getattr(switches, a)]
    if off:
        return f"controller.{law_config(cfg).controller.kind}.ablation.{', '.join(off)} off"
    return None


#: The controller output behind each run signal the checks read (where the names differ).
_PORT_OF = {"s": "sliding_surface"}
#: Run signals that a controller derives (:attr:`Controller.derive`) rather than outputs.
DERIVED = {"S1": "transformed error S1 (20)"}


def law_config(cfg: Config) -> Config:
    """The config whose controller implements the paper's law: ``cfg``, or its first such kind.

    The bounds, sampled states and sweeps check the paper's law; for a
    controller without one (:attr:`Controller.law`) they use the config's
    block of the first registered kind that has one.
    """
    if REGISTRY.get(cfg.controller.kind).law is not None:
        return cfg
    kind = next(k for k in REGISTRY.kinds() if REGISTRY.get(k).law is not None)
    return with_kind(cfg, kind)


def law_of(cfg: Config) -> ControlParams:
    """The paper-law constants (41)-(43) the checks use for ``cfg`` (:func:`law_config`)."""
    law = law_config(cfg)
    return law_params(law.controller.kind, law.controller.params)
