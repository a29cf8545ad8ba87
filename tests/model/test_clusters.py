"""Cluster statistics behind the neuron-distribution figures, on hand-made ensembles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from senmp.errors import SenmpError
from senmp.model.clusters import (
    centre_of_gravity,
    circular_mean_phase,
    cluster_stats,
    feedback_radius,
    mean_feedback,
    mean_sigma,
    sigma_of,
    spatial_spread,
)
from senmp.model.genome import FEEDBACK, PHASE, SIGMA, TAU, X, Y


def ensemble(networks: int, neurons: int) -> np.ndarray:
    return np.zeros((networks, neurons, 6))


def test_centre_of_gravity_is_the_mean_position_of_each_cluster() -> None:
    pop = ensemble(3, 2)
    pop[:, 0, X] = [0.0, 1.0, 5.0]
    pop[:, 0, Y] = [-1.0, -2.0, 0.0]
    pop[:, 1, X] = [2.0, 2.0, 2.0]
    pop[:, 1, Y] = [0.3, 0.6, 0.0]
    np.testing.assert_allclose(centre_of_gravity(pop), [[2.0, -1.0], [2.0, 0.3]])


def test_sigma_is_read_from_the_stored_two_sigma_squared() -> None:
    # offsetsigma 0.050 is 2σ², so σ² = 0.025 (Appendix A)
    assert sigma_of(0.05) == pytest.approx(math.sqrt(0.025))
    pop = ensemble(2, 1)
    pop[:, 0, SIGMA] = [2 * 0.1**2, 2 * 0.3**2]
    # the mean of the neurons' σ, not the root of the mean σ² (which would be 0.2236)
    np.testing.assert_allclose(mean_sigma(pop), [0.2])


def test_phase_is_a_circular_mean() -> None:
    pop = ensemble(2, 4)
    pop[:, 0, PHASE] = [math.pi - 0.1, -math.pi + 0.1]  # straddles ±π: mean π, not 0
    pop[:, 1, PHASE] = [0.5 + 2 * math.pi, 0.5 - 4 * math.pi]  # unwrapped phases: same direction
    pop[:, 2, PHASE] = [0.0, math.pi / 2]
    pop[:, 3, PHASE] = [0.3, 0.3 + math.pi]  # opposite directions: no mean
    angle, length = circular_mean_phase(pop)
    np.testing.assert_allclose(angle, [math.pi, 0.5, math.pi / 4, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        length, [math.cos(0.1), 1.0, math.sqrt(2) / 2, 0.0], atol=1e-12
    )


def test_circular_mean_agrees_with_scipy_on_random_unwrapped_phases() -> None:
    rng = np.random.default_rng(7)
    pop = ensemble(24, 9)
    centres = rng.uniform(-math.pi, math.pi, 9)
    turns = rng.integers(-5, 6, (24, 9)) * 2 * math.pi
    pop[:, :, PHASE] = centres + rng.normal(0.0, 0.6, (24, 9)) + turns
    angle, length = circular_mean_phase(pop)
    ref = stats.circmean(pop[:, :, PHASE], high=math.pi, low=-math.pi, axis=0)
    diff = np.angle(np.exp(1j * (angle - ref)))
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)
    assert np.all(angle > -math.pi) and np.all(angle <= math.pi)
    ref_length = np.abs(np.exp(1j * pop[:, :, PHASE]).mean(axis=0))
    np.testing.assert_allclose(length, ref_length, atol=1e-12)


def test_feedback_mean_and_circle_radius() -> None:
    pop = ensemble(4, 3)
    pop[:, 0, FEEDBACK] = [0.2, 0.4, 0.6, 0.8]
    pop[:, 1, FEEDBACK] = [-1.0, -2.0, -3.0, -6.0]
    pop[:, 2, FEEDBACK] = [0.5, -0.5, 0.25, -0.25]
    pop[:, :, SIGMA] = 2 * 0.2**2
    phi = mean_feedback(pop)
    np.testing.assert_allclose(phi, [0.5, -3.0, 0.0])
    # scaled by σ, equal to σ at |φ| = 1 and saturating beyond (thesis §7.2.1)
    np.testing.assert_allclose(feedback_radius(phi, mean_sigma(pop)), [0.1, 0.2, 0.0])


def test_spatial_spread_is_rms_distance_from_the_centre() -> None:
    pop = ensemble(4, 1)
    pop[:, 0, X] = [1.0, -1.0, 3.0, 3.0]
    pop[:, 0, Y] = [0.0, 0.0, 1.0, -1.0]
    # centre (1.5, 0); squared distances 0.25, 6.25, 3.25, 3.25
    np.testing.assert_allclose(spatial_spread(pop), [math.sqrt(13.0 / 4.0)])


def test_cluster_stats_matches_a_loop_over_clusters() -> None:
    rng = np.random.default_rng(3)
    pop = rng.normal(size=(5, 6, 6))
    pop[:, :, SIGMA] = np.abs(pop[:, :, SIGMA])
    st = cluster_stats(pop)
    assert st.n == 6
    for k in range(6):
        col = pop[:, k, :]
        assert st.centre[k] == pytest.approx([col[:, X].mean(), col[:, Y].mean()])
        assert st.sigma[k] == pytest.approx(np.mean([math.sqrt(s / 2) for s in col[:, SIGMA]]))
        z = sum(complex(math.cos(t), math.sin(t)) for t in col[:, PHASE]) / 5
        assert st.phase[k] == pytest.approx(math.atan2(z.imag, z.real))
        assert st.phase_resultant[k] == pytest.approx(abs(z))
        assert st.feedback[k] == pytest.approx(col[:, FEEDBACK].mean())
        assert st.tau[k] == pytest.approx(col[:, TAU].mean())
    np.testing.assert_allclose(st.feedback_radius, np.minimum(np.abs(st.feedback), 1) * st.sigma)


@pytest.mark.parametrize("shape", [(4, 6), (2, 3, 5), (0, 3, 6), (2, 0, 6)])
def test_wrong_shapes_are_one_line_errors(shape: tuple[int, ...]) -> None:
    with pytest.raises(SenmpError, match=r"\(N, n, 6\)"):
        cluster_stats(np.zeros(shape))
