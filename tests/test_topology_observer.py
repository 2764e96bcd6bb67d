import control
import numpy as np
import pytest
from scipy.linalg import solve_continuous_are
from wingman.controllers.model import axis_matrices
from wingman.controllers.observer import DiscreteObserver, lqr_correction, scalar_correction
from wingman.controllers.topology import Topology, TopologyError
from wingman.validation.loop.metrics import observer_convergence_s
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate

PAPER_LAMBDA = np.array(
    [
        [0, 0, 1, 0, 0],
        [0, 0, 0, 1, 0],
        [0, 0, 0, 0, 1],
        [1, 0, 0, 0, 0],
        [0, 1, 0, 0, 0],
    ],
    dtype=float,
)


def paper_topology() -> Topology:
    return Topology(PAPER_LAMBDA, np.array([1.0, 0, 0, 0]))


def test_laplacian_counts_the_leader_link_in_the_degree():
    lap = paper_topology().laplacian()
    expect = np.array(
        [
            [1, 0, -1, 0],  # UAV1 <- UAV3
            [0, 1, 0, -1],  # UAV2 <- UAV4
            [0, 0, 1, 0],  # UAV3 <- leader (degree only)
            [-1, 0, 0, 1],  # UAV4 <- UAV1
        ],
        dtype=float,
    )
    np.testing.assert_array_equal(lap, expect)


def test_observer_matrix_has_positive_real_eigenvalues_for_a_spanning_tree():
    top = paper_topology()
    assert top.unreachable_followers() == []
    assert np.linalg.eigvals(top.observer_matrix()).real.min() > 0  # Lemma A1


def test_spanning_tree_check_names_the_unreachable_followers():
    adj = PAPER_LAMBDA.copy()
    adj[2, 4] = 0  # UAV2 no longer hears UAV4
    adj[4, 1] = 0  # UAV4 no longer hears UAV1
    top = Topology(adj, np.array([1.0, 0, 0, 0]))
    assert top.unreachable_followers() == [2, 4]
    with pytest.raises(TopologyError, match="UAV2, UAV4"):
        top.require_spanning_tree()
    with pytest.raises(TopologyError):
        DiscreteObserver(top, scalar_correction(10.0), 1 / 60)


def test_coupling_forms():
    top = paper_topology()
    k = np.array([5.2, 4.8, 5.9, 6.4])
    theta = np.diag(k)
    np.testing.assert_allclose(
        top.coupling_matrix(k, 0.3, "plus_laplacian"), theta + 0.3 * top.laplacian()
    )
    np.testing.assert_allclose(
        top.coupling_matrix(k, 0.3, "minus_adjacency"), theta - 0.3 * PAPER_LAMBDA[1:, 1:]
    )
    with pytest.raises(TopologyError):
        top.coupling_matrix(k[:3], 0.3, "plus_laplacian")


def test_observer_converges_from_zero_within_3_s():
    run = simulate(load_scenario("observer-zero"))[0]
    e = np.linalg.norm(run.xhat - run.x0[:, None], axis=-1)
    assert e[0].min() > 1000  # it really starts far away
    assert e[run.t_s.searchsorted(10.0)].max() < 1e-6 * e[0].max()
    t_conv = observer_convergence_s(run)
    assert t_conv is not None and t_conv < 3.0


def test_observer_tracks_a_moving_leader_without_steady_error():
    top = paper_topology()
    obs = DiscreteObserver(top, scalar_correction(10.0), 1 / 60)
    x0 = np.array([[0.0, 0, 0, 50.0, 2.0, -1.0]])
    xhat = np.zeros((1, 4, 6))
    for _ in range(600):
        xhat = obs.step(xhat, x0)
        x0 = x0 + np.array([[50.0, 2.0, -1.0, 0, 0, 0]]) / 60
    np.testing.assert_allclose(xhat[0], np.repeat(x0, 4, axis=0), atol=1e-8)


def test_lqr_observer_gain_is_the_are_solution():
    top = paper_topology()
    correction, c = lqr_correction(top, 2.0, 3.0, 0.5)
    a2, b2 = axis_matrices()
    p = solve_continuous_are(a2, b2, np.diag([2.0, 3.0]), np.array([[0.5]]))
    k = b2.T @ p / 0.5
    alpha = np.linalg.eigvals(top.observer_matrix()).real.min()
    assert c == pytest.approx(1 / (2 * alpha))
    np.testing.assert_allclose(correction, c * b2 @ k, rtol=1e-8)
    # Appendix B: A - c lambda_i B K is Hurwitz for every eigenvalue of L + G.
    for lam in np.linalg.eigvals(top.observer_matrix()):
        assert np.linalg.eigvals(a2 - c * lam * b2 @ k).real.max() < 0
    assert control.lqr(a2, b2, np.diag([2.0, 3.0]), 0.5)[0].shape == (1, 2)
