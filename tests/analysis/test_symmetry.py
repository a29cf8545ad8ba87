"""The least-squares mirror axis of Fig. 46 (§8.2) on hand-made point sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from senmp.analysis.symmetry import (
    axis_segment,
    config_pairs,
    ensemble_symmetry,
    mirror_axis,
    navigation_pairs,
    output_pairs,
    pairs_by_angle,
    reflect,
    robot_input_groups,
    symmetry_by_generation,
)
from senmp.config import loads_config
from senmp.errors import SenmpError
from senmp.model.genome import X, Y
from senmp.model.network import NetworkSpec


def symmetric_set(angle: float, point: tuple[float, float], rng: np.random.Generator,
                  pairs: int = 5, on_axis: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Points mirrored exactly across the line through ``point`` at ``angle``, and their pairs."""
    left = rng.uniform(-1, 1, (pairs, 2))
    right = reflect(left, np.array(point), angle)
    u = np.array([math.cos(angle), math.sin(angle)])
    centre = np.array(point) + rng.uniform(-1, 1, (on_axis, 1)) * u  # their own twins
    pts = np.vstack([left, right, centre])
    idx = [(i, i + pairs) for i in range(pairs)] + [(2 * pairs + k,) * 2 for k in range(on_axis)]
    return pts, np.array(idx)


def same_line(angle_a: float, angle_b: float) -> float:
    """Distance between two line directions, modulo π."""
    return abs(math.remainder(angle_a - angle_b, math.pi))


def test_reflection_is_an_involution_and_fixes_the_axis():
    p = np.array([[0.3, -1.2], [2.0, 0.5]])
    back = reflect(reflect(p, np.array([1.0, 2.0]), 0.7), np.array([1.0, 2.0]), 0.7)
    np.testing.assert_allclose(back, p, atol=1e-15)
    on = np.array([[1.0 + math.cos(0.7), 2.0 + math.sin(0.7)]])
    np.testing.assert_allclose(reflect(on, np.array([1.0, 2.0]), 0.7), on, atol=1e-15)


def test_vertical_axis_of_a_hand_made_pattern():
    # (±1, 0) and (±2, 1) twins, (0, 3) its own twin: the axis is x = 0, direction 90°.
    pts = np.array([[1.0, 0.0], [-1.0, 0.0], [2.0, 1.0], [-2.0, 1.0], [0.0, 3.0]])
    axis = mirror_axis(pts, [(0, 1), (2, 3), (4, 4)])
    assert axis.angle == pytest.approx(math.pi / 2, abs=1e-12)
    assert axis.point[0] == pytest.approx(0.0, abs=1e-12)
    assert axis.offset == pytest.approx(0.0, abs=1e-12)
    assert axis.mean_residual < 1e-12 and axis.determined


@pytest.mark.parametrize("angle,point", [
    (0.0, (0.0, 0.0)), (0.3, (1.0, -2.0)), (math.pi / 2, (-0.5, 0.25)), (2.5, (3.0, 4.0)),
    (math.pi - 1e-3, (0.0, 1.0)),
])
def test_exact_axis_is_recovered(angle, point):
    pts, pairs = symmetric_set(angle, point, np.random.default_rng(7))
    axis = mirror_axis(pts, pairs)
    assert same_line(axis.angle, angle) < 1e-12
    # the recovered line passes through ``point``: its normal distance is 0
    assert abs(axis.normal @ (np.array(point) - axis.point)) < 1e-12
    assert axis.mean_residual < 1e-12 and 0.0 <= axis.angle < math.pi


def test_rigid_motion_moves_the_axis_and_keeps_the_residual():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(9, 2))  # not symmetric: a residual to keep
    pairs = [(0, 1), (2, 3), (4, 5), (6, 7), (8, 8)]
    base = mirror_axis(pts, pairs)
    rot, shift = 0.9, np.array([2.0, -1.5])
    r = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    moved = mirror_axis(pts @ r.T + shift, pairs)
    assert same_line(moved.angle, base.angle + rot) < 1e-12
    np.testing.assert_allclose(moved.point, r @ base.point + shift, atol=1e-12)
    np.testing.assert_allclose(moved.residuals, base.residuals, atol=1e-12)


def test_closed_form_is_the_least_squares_minimum():
    rng = np.random.default_rng(11)
    pts, pairs = symmetric_set(0.4, (0.2, 0.1), rng)
    pts = pts + rng.normal(scale=0.05, size=pts.shape)
    axis = mirror_axis(pts, pairs)
    p, q = pts[pairs[:, 0]], pts[pairs[:, 1]]

    def energy(angle, h):  # the line {x : n·x = h}
        n = np.array([-math.sin(angle), math.cos(angle)])
        return float(((reflect(p, h * n, angle) - q) ** 2).sum())

    best = energy(axis.angle, axis.offset)
    assert best == pytest.approx((axis.residuals ** 2).sum(), rel=1e-12)
    from scipy.optimize import minimize

    for start in ([0.0, 0.0], [1.5, 0.5], [2.8, -0.3]):
        res = minimize(lambda v: energy(v[0], v[1]), start, method="Nelder-Mead",
                       options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
        assert res.fun >= best - 1e-12  # no direction or offset does better
    for da, dh in [(1e-4, 0.0), (-1e-4, 0.0), (0.0, 1e-4), (0.0, -1e-4)]:
        assert energy(axis.angle + da, axis.offset + dh) > best


def test_residual_grows_with_noise():
    pts, pairs = symmetric_set(1.1, (0.5, -0.5), np.random.default_rng(5), pairs=8)
    noise = np.random.default_rng(9).normal(size=pts.shape)
    residual = [mirror_axis(pts + s * noise, pairs).mean_residual for s in (0, 0.01, 0.05, 0.2)]
    assert residual[0] < 1e-12
    assert residual == sorted(residual) and residual[1] > 0
    small = mirror_axis(pts + 0.001 * noise, pairs)
    assert same_line(small.angle, 1.1) < 0.01  # small noise, nearly the same axis


def test_degenerate_sets_are_flagged():
    axis = mirror_axis(np.array([[1.0, 1.0], [1.0, 1.0]]), [(0, 1)])
    assert not axis.determined and axis.mean_residual == 0.0
    with pytest.raises(SenmpError, match="at least one pair"):
        mirror_axis(np.zeros((2, 2)), [])
    with pytest.raises(SenmpError, match="outside"):
        mirror_axis(np.zeros((2, 2)), [(0, 2)])
    with pytest.raises(SenmpError, match="not finite"):
        mirror_axis(np.array([[0.0, np.nan], [1.0, 0.0]]), [(0, 1)])


def test_axis_segment_spans_the_points():
    pts = np.array([[1.0, 0.0], [-1.0, 0.0], [2.0, 1.0], [-2.0, 1.0], [0.0, 3.0]])
    axis = mirror_axis(pts, [(0, 1), (2, 3), (4, 4)])
    seg = axis_segment(axis, pts, margin=0.1)
    # projections onto x = 0 span y ∈ [0, 3]; 10 % more at both ends
    ends = sorted(seg[:, 1].tolist())
    assert ends == pytest.approx([-0.3, 3.3], abs=1e-12)
    np.testing.assert_allclose(seg[:, 0], 0.0, atol=1e-12)


# -- the robot's twins ---------------------------------------------------------------------------


def test_sonar_twins_are_i_and_count_minus_one_minus_i():
    sonars, bumpers = robot_input_groups(7, 2)
    assert pairs_by_angle(sonars) == [(0, 6), (1, 5), (2, 4), (3, 3)]  # centre sonar: itself
    assert pairs_by_angle(robot_input_groups(9, 0)[0]) == [(i, 8 - i) for i in range(5)]
    assert pairs_by_angle(bumpers, start=7) == [(7, 8)]  # right ↔ left
    assert pairs_by_angle(robot_input_groups(7, 4)[1]) == [(0, 1), (2, 3)]
    # 8 sonars are −3…4 (the extra one on the left): the leftmost has no twin
    assert pairs_by_angle(robot_input_groups(8, 0)[0]) == [(0, 6), (1, 5), (2, 4), (3, 3)]


def test_wheel_outputs_pair_left_with_right():
    assert output_pairs(2, 40) == [(40, 41)]
    assert output_pairs(4, 40) == [(40, 42), (41, 43)]  # left = y0 − y1, right = y2 − y3
    with pytest.raises(SenmpError, match="2 or 4 outputs"):
        output_pairs(3, 0)


_NAV = """<controller epochs='1'><robotserver sonarcount='7' bumpers='2'/><senmp configs='3'>
  <neuralnetwork biasnodes='2'>
    <layer id='0' size='9' type='input' function='linear' time='0'/>
    <layer id='1' size='4' function='pulsed' time='2'/>
    <layer id='2' size='2' type='output' function='tanh' time='4'/>
    <connection from='0' to='1,2' function='forward' time='1'/>
    <connection from='1' to='2' function='forward' time='3'/>
    <interval id='forward' begin='0' end='4'/>
    <interval id='recurrent' begin='5' end='5'/>
  </neuralnetwork></senmp></controller>"""


def test_navigation_pairs_and_a_symmetric_ensemble():
    spec = NetworkSpec.from_config(loads_config(_NAV).network)  # 9 + 2 bias, 4 hidden, 2 out
    pairs = navigation_pairs(spec, robot_input_groups(7, 2))
    assert pairs.tolist() == [[0, 6], [1, 5], [2, 4], [3, 3], [7, 8], [15, 16]]
    rng = np.random.default_rng(2)
    pop = rng.normal(size=(3, spec.n, 6))
    # make the cluster means mirror images across the line x = 0.25 (direction 90°)
    for i, j in pairs:
        pop[:, j, X] = 0.5 - pop[:, i, X] if i != j else 0.25
        pop[:, j, Y] = pop[:, i, Y]
    axis = ensemble_symmetry(pop, pairs)
    assert same_line(axis.angle, math.pi / 2) < 1e-12
    assert axis.point[0] == pytest.approx(0.25, abs=1e-12) and axis.mean_residual < 1e-12
    assert set(axis.summary()) >= {"angle_deg", "offset", "mean_residual", "relative_residual"}
    with pytest.raises(SenmpError, match="the network has 9"):
        navigation_pairs(spec, robot_input_groups(7, 4))


def test_pairs_of_the_thesis_navigation_file(thesis_file):
    import senmp

    config = senmp.load_config(thesis_file("navigation"))  # 7 sonars, 2 bumpers, 2 bias, 2 out
    spec = NetworkSpec.from_config(config.network)
    pairs = config_pairs(config, spec)
    assert pairs.tolist() == [[0, 6], [1, 5], [2, 4], [3, 3], [7, 8], [71, 72]]
    with pytest.raises(SenmpError, match="navigation ensembles, not <xorsystem>"):
        config_pairs(senmp.load_config(thesis_file("xor")), spec)


def test_symmetry_of_the_first_and_last_generation():
    spec = NetworkSpec.from_config(loads_config(_NAV).network)
    pairs = navigation_pairs(spec, robot_input_groups(7, 2))
    rng = np.random.default_rng(4)
    run = rng.normal(size=(3, 2, spec.n, 6))  # 3 generations; the last one made symmetric
    for i, j in pairs:
        run[2, :, j, X] = -run[2, :, i, X] if i != j else 0.0
        run[2, :, j, Y] = run[2, :, i, Y]
    axes = symmetry_by_generation(run, pairs)
    assert list(axes) == [1, 3]
    assert axes[3].mean_residual < 1e-12 < axes[1].mean_residual
    assert list(symmetry_by_generation(run, pairs, [2, 2])) == [2]
    with pytest.raises(SenmpError, match="generation 4 is outside the run's 1..3"):
        symmetry_by_generation(run, pairs, [4])
