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
