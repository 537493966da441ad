"""When a check applies to a run or a config, and why not otherwise.

A check does not apply when a signal it reads is absent from the run, or when
the run is not the system its theorem is about; :func:`why_not` returns the
reason as the report prints it after "not applicable: ".
"""

from __future__ import annotations

from collections.abc import Collection, Iterable

from ..config import Config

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
        The ``controller.ablation`` switches that must be on.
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
            return f"{', '.join(missing)} absent"
    c = cfg.controller
    if paper_run and c.kind != "paper":
        return f"controller.kind is {c.kind!r}, not the paper controller"
    off = [a for a in ablations if not getattr(c.ablation, a)]
    if off:
        return f"controller.ablation.{', '.join(off)} off"
    return None
