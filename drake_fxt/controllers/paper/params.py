"""The paper controller's config block ``controller.paper`` (Section 4 defaults).

Symbols follow the paper: ``M0`` (3); ``H1, H2, m1, n1, p1, q1`` (24);
``Lambda1, Lambda2, m2, n2, p2, q2, mu`` (29)-(30); ``K1, K2, m3, n3, p3, q3``
(41); ``kN`` (Remark 1); ``kd, r1..r4`` (42)-(43); ``eta`` and
``rbf_centers`` (14); ``U`` the bound of |u - v| in (2), (24), (41).  The
envelope (16)-(17) is ``scenario.envelope``.
"""

import dataclasses as dc

from .. import Envelope, per_joint

# NOTE: no ``from __future__ import annotations``: pydrake's YAML loader reads
# the real types of the fields.


def _floats(*values: float) -> dc.Field:
    return dc.field(default_factory=lambda: list(values))


#: ``controller.paper.rbf.form`` values: the paper's regressor (14), or the scaled one.
RBF_FORMS = ("paper", "scaled")
#: The input-range keys of ``controller.paper.rbf`` (one value, n values, or ``model``).
RBF_RANGE_KEYS = ("position_lower", "position_upper", "velocity_max")


@dc.dataclass
class AblationConfig:
    """Switches for the paper controller's parts (all on: the paper).

    ``auxiliary``: the anti-saturation system (24) (off: hbar = 0);
    ``prescribed_performance``: the transform (20) (off: S1 = z1, h = 1, Psi = 0);
    ``adaptation``: the laws (42)-(43) (off: theta_hat = tau_hat = 0);
    ``fixed_time_surface``: the exponents of (29)-(30) (off: all 1, a linear surface).
    """

    auxiliary: bool = True
    prescribed_performance: bool = True
    adaptation: bool = True
    fixed_time_surface: bool = True


@dc.dataclass
class RbfConfig:
    """The form of the RBF regressor phi(Z), Z = [q; qdot] (14).

    ``form: paper`` is the paper's network: the grid of ``rbf_centers`` in
    every input, width ``eta[i]``; its phi^T phi grows like about 4.5^(2n).
    ``form: scaled`` evaluates that network at ``Zhat = (Z - m) / r``, each
    input's range mapped onto [-1, 1], and divides each of its 2n factors by
    the factor's maximum, so that phi^T phi lies in (0, 1] for any n
    (docs/paper-notes.md).  The ranges: angle i in ``[position_lower[i],
    position_upper[i]]``, velocity i in ``[-velocity_max[i], velocity_max[i]]``;
    each key is one value, n values, or ``model`` (written ``[]``): the
    model's joint limits, a joint without a finite one keeping [-1, 1].
    """

    form: str = "paper"
    position_lower: list[float] = per_joint(model=True)
    position_upper: list[float] = per_joint(model=True)
    velocity_max: list[float] = per_joint(model=True)


@dc.dataclass
class PaperParams:
    """The paper controller's constants (Section 4 for its 2-joint arm).

    Diagonal matrices are given by their diagonals.  ``sign_width > 0``
    replaces sign(x) by tanh(x / sign_width).  ``envelope`` is
    ``scenario.envelope`` (the config fills it).
    """

    M0: list[float] = per_joint(2.0, 4.0)
    H1: list[float] = per_joint(10.0, 10.0)
    H2: list[float] = per_joint(10.0, 10.0)
    Lambda1: list[float] = per_joint(5.0, 3.0)
    Lambda2: list[float] = per_joint(5.0, 4.0)
    K1: list[float] = per_joint(8.0, 8.0)
    K2: list[float] = per_joint(8.0, 8.0)
    m1: int = 21
    n1: int = 17
    p1: int = 11
    q1: int = 17
    m2: int = 23
    n2: int = 17
    p2: int = 17
    q2: int = 23
    m3: int = 37
    n3: int = 29
    p3: int = 31
    q3: int = 33
    mu: float = 0.1
    kN: float = 5.0
    kd: float = 15.0
    r1: float = 3.0
    r2: float = 3.0
    r3: float = 0.9
    r4: float = 0.9
    eta: list[float] = per_joint(3.0, 5.0)
    rbf_centers: list[float] = _floats(-1.0, -0.5, 0.0, 0.5, 1.0)
    rbf: RbfConfig = dc.field(default_factory=RbfConfig)
    U: float = 0.0
    sign_width: float = 0.0
    ablation: AblationConfig = dc.field(default_factory=AblationConfig)
    envelope: Envelope = dc.field(default_factory=Envelope)
