"""The complete 20 s paper run (Section 4) through the command line, and per implementation."""

import functools
import json

import numpy as np
import pytest

from drake_fxt.cli import EXIT_OK, main
from drake_fxt.metrics import T_STEADY


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "run"
    rc = main(["simulate", "--out", str(out), "--quiet"])
    return rc, out, json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
def test_paper_run_completes_inside_the_envelope(paper_run):
    rc, out, m = paper_run
    assert rc == EXIT_OK
    assert m["status"] == "complete" and m["t_end"] == pytest.approx(20.0)
    assert m["envelope_held"] is True and m["envelope_first_exit_time"] is None
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "complete"


@pytest.mark.slow
def test_paper_run_tracks_within_fixed_time(paper_run):
    _, out, m = paper_run
    # Figs. 3-4: the errors settle to a small region of zero within a few seconds.
    assert max(m["max_abs_z1_window"]) < 0.01
    assert all(t is not None and t < 5.0 for t in m["settling_time"]["0.05"])
    assert all(t is not None and t < 10.0 for t in m["settling_time"]["0.02"])
    # The metrics are those of the logged trajectory.
    with np.load(out / "trajectory.npz") as d:
        t, z1 = d["t"], d["z1"]
    win = t >= T_STEADY
    np.testing.assert_allclose(m["max_abs_z1_window"], np.abs(z1[win]).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(m["rms_z1_window"], np.sqrt(np.mean(z1[win] ** 2, axis=0)),
                               rtol=1e-12)
    dt = t[1] - t[0]
    for th, times in m["settling_time"].items():
        for j, ts in enumerate(times):  # below from ts on, and above just before it
            err = np.abs(z1[:, j])
            assert np.all(err[t >= ts + dt / 2] < float(th)), (th, j)
            assert np.any(err[(t >= ts - 2 * dt) & (t <= ts)] >= float(th)), (th, j)


@pytest.mark.slow
def test_paper_run_saturates_and_adapts(paper_run):
    _, out, m = paper_run
    # Figs. 9-10: v exceeds the limit while u stays within it.
    assert min(m["max_abs_v"]) > 50.0 and max(m["max_abs_u"]) <= 50.0
    assert all(0.0 < f < 0.2 for f in m["saturated_fraction"])
    with np.load(out / "trajectory.npz") as z:
        d = dict(z)
    np.testing.assert_array_equal(d["u"], np.clip(d["v"], -50, 50))
    # Fig. 11: hbar is driven while saturated and returns to (near) zero.
    assert np.abs(d["hbar"]).max() > 1.0
    assert np.abs(d["hbar"][d["t"] > 5]).max() < 1e-3
    # Fig. 12: theta_hat grows from 0 during the transient, then stays bounded: from
    # t = 5 s on it repeats with the reference's period 2 pi and does not drift.
    t, theta, tau = d["t"], d["theta_hat"], d["tau_hat"]
    assert theta[0] == 0.0 and tau[0] == 0.0
    assert t[np.argmax(theta)] < 1.0 and np.all(theta[t > 0.1] > 0) and np.all(tau[t > 0.1] > 0)
    first, last = (t >= 5) & (t < 5 + 2 * np.pi), t >= 20 - 2 * np.pi
    for x in (theta, tau):
        np.testing.assert_allclose([x[last].min(), x[last].max()],
                                   [x[first].min(), x[first].max()], rtol=0.01)
    assert m["theta_hat_final"] == theta[-1] and m["tau_hat_final"] == tau[-1]


@pytest.mark.slow
def test_paper_run_layout(paper_run):
    from _layout import run_layout_problems

    _, out, _ = paper_run
    assert run_layout_problems(out) == []


@functools.cache
def _run(implementation: str, t_final: float):
    from drake_fxt.config import config_from_yaml_text
    from drake_fxt.run import simulate

    return simulate(config_from_yaml_text(
        f"scenario:\n  t_final: {t_final}\ncontroller:\n  implementation: {implementation}\n"))


@functools.cache
def _metrics(implementation: str, t_final: float) -> dict:
    from drake_fxt.metrics import compute_metrics

    return compute_metrics(_run(implementation, t_final))


#: The horizon of the comparison: 3 s, the transient, the saturated phase and the settling
#: below 0.05 and 0.02 (by 2.2 s), with the window [1.5, 3] of a short run.  The whole 20 s
#: run took 19 s compiled (its MultibodyPlant costs about 80 us an evaluation), and 3 s
#: take 12 s per-equation; benchmarks/metrics_before.py compares every implementation's
#: 20 s run.
HORIZON = 3.0


@pytest.mark.slow
@pytest.mark.parametrize("implementation", ["compiled", "reference"])
def test_every_implementation_gives_the_paper_run(implementation):
    """Issue 5's accuracy bar between the default (fused) and the other implementations."""
    fused = _metrics("fused", HORIZON)
    other = _metrics(implementation, HORIZON)
    assert other["status"] == fused["status"] == "complete"
    np.testing.assert_allclose(other["max_abs_z1_window"], fused["max_abs_z1_window"],
                               rtol=0.01)
    for th in ("0.05", "0.02"):
        np.testing.assert_allclose(other["settling_time"][th], fused["settling_time"][th],
                                   atol=0.01)
    np.testing.assert_allclose(other["theta_hat_final"], fused["theta_hat_final"], rtol=0.01)
    np.testing.assert_allclose(other["tau_hat_final"], fused["tau_hat_final"], rtol=0.01)
    np.testing.assert_allclose(other["saturated_fraction"], fused["saturated_fraction"],
                               atol=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("implementation", ["fused", "compiled"])
def test_implementations_give_the_same_run(implementation):
    """The traces over the first 1.5 s, against the reference implementation's."""
    ref, res = _run("reference", HORIZON), _run(implementation, HORIZON)
    assert res.status == ref.status == "complete"
    np.testing.assert_array_equal(res.t, ref.t)
    assert set(res.signals) == set(ref.signals)
    rows = res.t <= 1.5
    # Same equations and integrator; the error-controlled steps differ only by
    # rounding, so the runs agree to the integrator's accuracy.
    for key, atol in (("q", 1e-5), ("z1", 1e-5), ("hbar", 1e-3), ("theta_hat", 1e-3),
                      ("tau_hat", 1e-3), ("q_des", 0.0), ("sigma", 0.0)):
        np.testing.assert_allclose(res.signals[key][rows], ref.signals[key][rows], rtol=0,
                                   atol=atol, err_msg=key)
    # v amplifies z1's differences by the high gains of (41) and chatters through
    # sign(s): compare it in the median, relative to its size
    dv = np.abs(res.signals["v"][rows] - ref.signals["v"][rows])
    assert np.median(dv) < 1e-3 * np.median(np.abs(ref.signals["v"][rows]))
