"""drake_fxt.MakeFixedTimeController: the paper's controller (24), (29)-(43) as a Diagram.

Its ports on the paper's 2-link arm and on the 3-link arm, for both
implementations and the ablations; its outputs and derivatives against
drake_fxt.math; its feedthrough; its errors; and the Section 4 defaults of
``drake_fxt.controllers.get("paper").params``.
"""

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
import yaml
from _helpers import feedthrough
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia

import drake_fxt
from drake_fxt import controllers
from drake_fxt.checks import ConfigError
from drake_fxt.config import load_config
from drake_fxt.controllers import per_joint_fields
from drake_fxt.controllers.paper import AblationConfig, PaperParams, control_params
from drake_fxt.controllers.paper.make import IMPLEMENTATIONS
from drake_fxt.math.adaptation import tau_hat_dot, theta_hat_dot
from drake_fxt.math.auxiliary import hbar_dot
from drake_fxt.math.control import controller_signals
from drake_fxt.math.envelope import performance_function
from drake_fxt.plant.model import ModelConfig, load_model, paper_model

RTOL = 1e-12
THREE_LINK = ModelConfig(file="package://drake_fxt/three_link_arm.urdf")
#: The outputs that are the controller's state: hbar (24), theta_hat (42), tau_hat (43).
STATE_OUTPUTS = ("hbar", "theta_hat", "tau_hat")


@pytest.fixture(scope="module")
def arms() -> dict[int, MultibodyPlant]:
    """The controller's plant by n: the paper's 2-link arm and the 3-link arm, finalized."""
    return {2: load_model(paper_model(), Path.cwd()).plant,
            3: load_model(THREE_LINK, Path.cwd()).plant}


def params_for(n: int, **changes) -> PaperParams:
    """The Section 4 block with each per-joint field's values cycled to n joints."""
    p = PaperParams(**changes)
    for path in per_joint_fields(PaperParams):
        *parents, leaf = path.split(".")
        owner = p
        for name in parents:
            owner = getattr(owner, name)
        values = getattr(owner, leaf)
        if values:  # [] is ``model``: read off the plant
            setattr(owner, leaf, [float(v) for v in np.resize(values, n)])
    return p


def port_sizes(diagram, kind: str) -> dict[str, int]:
    """``{name: size}`` of the diagram's input (``kind="input"``) or output ports."""
    count, get = ((diagram.num_input_ports(), diagram.get_input_port) if kind == "input"
                  else (diagram.num_output_ports(), diagram.get_output_port))
    return {get(i).get_name(): get(i).size() for i in range(count)}


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize("n", [2, 3])
def test_ports_of_both_implementations(arms, n, implementation):
    d = drake_fxt.MakeFixedTimeController(arms[n], params_for(n), implementation)
    assert d.get_name() == "fixed_time_controller"
    assert port_sizes(d, "input") == {"plant_state": 2 * n, "desired_state": 3 * n,
                                      "applied_torque": n}
    assert port_sizes(d, "output") == {"commanded_torque": n, "sliding_surface": n, "hbar": n,
                                       "theta_hat": 1, "tau_hat": 1}


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@pytest.mark.parametrize(("switch", "gone"), [("auxiliary", {"hbar"}),
                                              ("adaptation", {"theta_hat", "tau_hat"})])
def test_an_ablated_part_has_no_outputs(arms, implementation, switch, gone):
    p = PaperParams(ablation=AblationConfig(**{switch: False}))
    d = drake_fxt.MakeFixedTimeController(arms[2], p, implementation)
    full = {"commanded_torque", "sliding_surface", *STATE_OUTPUTS}
    assert set(port_sizes(d, "output")) == full - gone
    inputs = set(port_sizes(d, "input"))
    assert {"plant_state", "desired_state"} <= inputs <= {"plant_state", "desired_state",
                                                          "applied_torque"}
    if implementation == "reference":  # u feeds only the auxiliary system (24)
        assert ("applied_torque" in inputs) == (switch != "auxiliary")


def _instant(P, rng):
    """A time, [q; qdot], [q_d; qdot_d; qddot_d], u and [hbar; theta_hat; tau_hat] inside (16)."""
    n = P.n
    t = rng.uniform(0.0, 10.0)
    sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
    d = np.r_[rng.uniform(-2.0, 2.0, n), rng.normal(0.0, 2.0, n), rng.normal(0.0, 10.0, n)]
    frac = rng.uniform(-0.9, 0.9, n)
    z1 = np.where(frac < 0, frac * P.k1, frac * P.k2) * sigma
    x = np.r_[d[:n] + z1, d[n:2 * n] + rng.normal(0.0, 2.0, n)]
    xc = np.r_[rng.normal(0.0, 1.0, n), rng.uniform(0.0, 5.0, 2)]
    return t, x, d, rng.uniform(-50.0, 50.0, n), xc


def _diagram_at(diagram, t, x, d, u, xc):
    """The diagram's outputs by name and its state derivatives, its inputs fixed."""
    ctx = diagram.CreateDefaultContext()
    ctx.SetTime(t)
    for name, value in (("plant_state", x), ("desired_state", d), ("applied_torque", u)):
        diagram.GetInputPort(name).FixValue(ctx, value)
    ctx.SetContinuousState(xc)
    out = {diagram.get_output_port(i).get_name(): diagram.get_output_port(i).Eval(ctx)
           for i in range(diagram.num_output_ports())}
    return out, diagram.EvalTimeDerivatives(ctx).CopyToVector()


def _math_at(P, t, x, d, u, xc):
    """controller_signals (41) and the derivatives (24), (42), (43) of drake_fxt.math."""
    n = P.n
    hbar, theta, tau = xc[:n], xc[n], xc[n + 1]
    sg = controller_signals(t, x[:n], x[n:], d[:n], d[n:2 * n], d[2 * n:], hbar, theta, tau, P)
    xcdot = np.r_[
        hbar_dot(hbar, u, sg.v, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, P.U, P.sign_width),
        theta_hat_dot(theta, sg.s, sg.rbf_sq, P.kN, P.r1, P.r2, P.m3, P.n3, P.p3, P.q3),
        tau_hat_dot(tau, sg.s, P.kd, P.r3, P.r4, P.m3, P.n3, P.p3, P.q3)]
    return sg, xcdot


def _close(got, want):
    """|got - want| <= 1e-12 |want|, elementwise."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert np.all(np.abs(got - want) <= RTOL * np.abs(want)), (got, want, got - want)


@pytest.mark.parametrize(("n", "form"), [(2, "paper"), (3, "paper"), (3, "scaled")])
def test_both_implementations_are_the_math(arms, rng, n, form):
    """commanded_torque, sliding_surface and the state derivatives equal drake_fxt.math.

    With ``rbf.form: scaled`` the ranges are ``model``: the Diagrams read them
    off the 3-link arm's joint limits, the math is given those limits.
    """
    plant = arms[n]
    p = params_for(n)
    p = dc.replace(p, rbf=dc.replace(p.rbf, form=form))
    limits = dc.replace(p.rbf, position_lower=list(plant.GetPositionLowerLimits()),
                        position_upper=list(plant.GetPositionUpperLimits()),
                        velocity_max=list(plant.GetVelocityUpperLimits()))
    P = control_params(dc.replace(p, rbf=limits) if form == "scaled" else p)
    assert P.rbf_scaled == (form == "scaled")
    diagrams = [drake_fxt.MakeFixedTimeController(plant, p, impl) for impl in IMPLEMENTATIONS]
    for _ in range(20):
        instant = _instant(P, rng)
        sg, xcdot = _math_at(P, *instant)
        xc = instant[-1]
        for diagram in diagrams:
            out, got_xcdot = _diagram_at(diagram, *instant)
            _close(out["commanded_torque"], sg.v)
            _close(out["sliding_surface"], sg.s)
            _close(got_xcdot, xcdot)
            np.testing.assert_array_equal(np.r_[out["hbar"], out["theta_hat"], out["tau_hat"]],
                                          xc)  # the state is [hbar; theta_hat; tau_hat]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_state_outputs_have_no_direct_feedthrough(arms, implementation):
    """hbar, theta_hat and tau_hat are state, and u enters only hbar's derivative (24).

    So v does not depend on u = sat(v) at the same instant: no algebraic loop
    through the closed loop's saturation; v and s do depend on [q; qdot] and q_d.
    """
    ft = feedthrough(drake_fxt.MakeFixedTimeController(arms[2], None, implementation))
    assert len(ft) == 3 * 5
    for (inp, out), direct in ft.items():
        assert direct == (out not in STATE_OUTPUTS and inp != "applied_torque"), (inp, out)


def _plant_with_a_free_body() -> MultibodyPlant:
    """The paper's arm and a floating body: 9 positions, 2 actuated joints."""
    plant = MultibodyPlant(0.0)
    plant.AddRigidBody("ball", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    return load_model(paper_model(), Path.cwd(), plant).plant


@pytest.mark.parametrize(("make", "field"), [
    (lambda arm: drake_fxt.MakeFixedTimeController(_plant_with_a_free_body()), "plant"),
    (lambda arm: drake_fxt.MakeFixedTimeController(arm, control_params(PaperParams())),
     "params"),
    (lambda arm: drake_fxt.MakeFixedTimeController(arm, None, "fused"), "implementation"),
    (lambda arm: drake_fxt.MakeFixedTimeController(arm, params_for(3)), "params.M0"),
])
def test_bad_arguments_name_the_field(arms, make, field):
    with pytest.raises(ConfigError, match=rf"^{field}: "):
        make(arms[2])


def test_params_default_is_the_shipped_section_4_block():
    """get("paper").params() is paper.yaml's controller.paper block with scenario.envelope."""
    defaults = controllers.get("paper").params()
    assert defaults == load_config().controller.params
    text = (Path(drake_fxt.__file__).parent / "configs" / "paper.yaml").read_text()
    raw = yaml.safe_load(text)
    block = dict(raw["controller"]["paper"], envelope=raw["scenario"]["envelope"])
    block["rbf"] = {k: [] if v == "model" else v for k, v in block["rbf"].items()}
    assert dc.asdict(defaults) == block
