import numpy as np
import pytest

from drake_fxt.math.rbf import rbf_basis, rbf_grid, rbf_sq_norm, rbf_sq_norm_bruteforce

CENTRES = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])


def test_grid_has_625_nodes_for_two_joints():
    g = rbf_grid(CENTRES, 4)
    assert g.shape == (625, 4)
    assert len({tuple(r) for r in g}) == 625


def test_basis_by_hand():
    b = rbf_basis([0.0, 0.0], [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 2.0)
    np.testing.assert_allclose(b, [1.0, np.exp(-1 / 4), np.exp(-2 / 4)])


@pytest.mark.parametrize("eta", [3.0, 5.0, 0.7])
def test_factorised_equals_bruteforce_over_625_nodes(eta, rng):
    for _ in range(5):
        Z = rng.uniform(-2.5, 2.5, 4)
        fast = rbf_sq_norm(Z, CENTRES, eta)
        slow = rbf_sq_norm_bruteforce(Z, CENTRES, eta)
        assert fast == pytest.approx(slow, rel=1e-12)


def test_one_value_per_joint_width(rng):
    Z = rng.uniform(-1, 1, 4)
    both = rbf_sq_norm(Z, CENTRES, np.array([3.0, 5.0]))
    assert both.shape == (2,)
    assert both[0] == pytest.approx(rbf_sq_norm_bruteforce(Z, CENTRES, 3.0), rel=1e-12)
    assert both[1] == pytest.approx(rbf_sq_norm_bruteforce(Z, CENTRES, 5.0), rel=1e-12)


def test_factorised_for_one_and_three_joints(rng):
    for d in (2, 6):
        Z = rng.uniform(-1, 1, d)
        assert rbf_sq_norm(Z, CENTRES[::2], 1.5) == pytest.approx(
            rbf_sq_norm_bruteforce(Z, CENTRES[::2], 1.5), rel=1e-12)


def _paper_formula(Z, centres, eta):
    """(14)'s phi^T phi as the factorisation was written before the scaled form existed."""
    d2 = (np.asarray(Z)[:, None] - centres[None, :]) ** 2
    return np.prod(np.sum(np.exp(np.multiply.outer(-2.0 / (eta * eta), d2)), axis=-1), axis=-1)


@pytest.mark.parametrize("n", [2, 3, 7])
def test_default_form_is_the_papers_sum_bit_for_bit(n, rng, P):
    """The default (paper) form adds an identity map and a divisor of 1: no bit changes."""
    eta = rng.uniform(0.5, 6.0, n)
    for _ in range(20):
        Z = rng.uniform(-3.0, 3.0, 2 * n)
        np.testing.assert_array_equal(rbf_sq_norm(Z, CENTRES, eta), _paper_formula(Z, CENTRES, eta))
    from drake_fxt.math.control import regressor_sq_norm

    q, qdot = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
    np.testing.assert_array_equal(regressor_sq_norm(q, qdot, P),
                                  _paper_formula(np.r_[q, qdot], P.rbf_centers, P.eta))
