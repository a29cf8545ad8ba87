"""The mirror axis of a navigation ensemble's sensor and motor clusters (thesis §8.2, Fig. 46).

Fig. 46 shows a navigation ensemble whose input and output clusters arrange into an
approximately symmetric pattern, with the symmetry axis drawn. The robot is mirror-symmetric
about its heading: the sonar at angle a has a twin at −a, the right bumper a left one, the left
wheel's output a right one. A symmetric pattern is one where a single reflection of the plane
maps each cluster mean onto its twin's. The axis here is the least-squares such reflection
(docs/decisions.md, "Chapter 8 analyses"); the mean distance between a reflected cluster mean and
its twin is the figure of merit (0 for exact symmetry).

Least-squares mirror line (closed form). Reflection across the line through ``c`` with
direction angle α, ``u = (cos α, sin α)``, normal ``n = (−sin α, cos α)``:

    R(p) = c + M(p − c),   M = [[cos 2α, sin 2α], [sin 2α, −cos 2α]],   I − M = 2 n nᵀ,

so ``R(p) = M p + 2 (n·c) n``. Minimise ``E(α, c) = Σ_i ‖R(p_i) − q_i‖²`` over the m pairs
``(p_i, q_i)`` (a point that is its own twin — the centre sonar — is the pair ``(p, p)``).

1. Offset. Only ``h = n·c`` matters (moving c along u leaves the line). ``∂E/∂h = 0`` gives
   ``Σ n·(M p_i + 2h n − q_i) = 0``; as ``nᵀM = −nᵀ``, ``h = n·(p̄ + q̄)/2``: for every α the
   best line passes through the mean midpoint ``c* = (p̄ + q̄)/2``.
2. Angle. With ``p' = p − c*``, ``q' = q − c*``: ``E = Σ(‖p'‖² + ‖q'‖²) − 2 Σ q'ᵀ M p'``. In
   complex numbers ``z = x + iy``, ``M p' = e^{2iα} conj(p')``, hence ``q'ᵀ M p' =
   Re(e^{2iα} conj(p' q'))``; with ``S = Σ p'_i q'_i``, ``Σ q'ᵀ M p' = |S| cos(2α − arg S)``,
   largest at ``α* = ½ arg S`` (mod π), and ``E* = Σ(‖p'‖² + ‖q'‖²) − 2|S|``.

When ``S = 0`` (all points at one place, or a set symmetric about every line through c*) every
direction is as good; the axis is then flagged as not determined and α = 0 is returned.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from senmp.config.types import Config
from senmp.errors import SenmpError
from senmp.model.clusters import centre_of_gravity
from senmp.model.network import NetworkSpec
from senmp.tasks.navigation.spec import RobotServerConfig

_DETERMINED = 1e-12  # |S| below this fraction of the points' spread: the direction is arbitrary
_SAME_ANGLE = 1e-9


@dataclass(frozen=True)
class MirrorAxis:
    """The least-squares mirror line of a set of point pairs, and how well it fits.

    ``point`` is the mean midpoint of the pairs (on the axis), ``angle`` the axis direction in
    [0, π), ``residuals`` ``‖R(p_i) − q_i‖`` per pair, ``scale`` the RMS distance of the paired
    points from ``point`` (so ``relative_residual`` compares ensembles of any diameter).
    """

    point: np.ndarray
    angle: float
    residuals: np.ndarray
    scale: float
    determined: bool

    @property
    def direction(self) -> np.ndarray:
        return np.array([math.cos(self.angle), math.sin(self.angle)])

    @property
    def normal(self) -> np.ndarray:
        return np.array([-math.sin(self.angle), math.cos(self.angle)])

    @property
    def offset(self) -> float:
        """Signed distance of the line from the origin along :attr:`normal`: the line is
        ``{x : n·x = offset}``."""
        return float(self.normal @ self.point)

    @property
    def mean_residual(self) -> float:
        """The figure of merit: the mean distance between a reflected point and its twin."""
        return float(self.residuals.mean())

    @property
    def rms_residual(self) -> float:
        return float(np.sqrt((self.residuals ** 2).mean()))

    @property
    def relative_residual(self) -> float:
        """:attr:`mean_residual` over :attr:`scale` (0 = exact symmetry; NaN for one point)."""
        return self.mean_residual / self.scale if self.scale > 0 else math.nan

    def summary(self) -> dict[str, float | bool]:
        """The numbers a table or a JSON file reports."""
        return {"x": float(self.point[0]), "y": float(self.point[1]),
                "angle_deg": math.degrees(self.angle), "offset": self.offset,
                "mean_residual": self.mean_residual, "rms_residual": self.rms_residual,
                "relative_residual": self.relative_residual, "determined": self.determined}

    def reflect(self, points: np.ndarray) -> np.ndarray:
        """The mirror images of ``points`` ``(k, 2)`` across this axis."""
        return reflect(points, self.point, self.angle)


def reflect(points: np.ndarray, point: np.ndarray, angle: float) -> np.ndarray:
    """Mirror images ``(k, 2)`` of ``points`` across the line through ``point`` at ``angle``."""
    p = np.asarray(points, dtype=np.float64) - np.asarray(point, dtype=np.float64)
    c2, s2 = math.cos(2 * angle), math.sin(2 * angle)
    m = np.array([[c2, s2], [s2, -c2]])
    return p @ m.T + np.asarray(point, dtype=np.float64)


def mirror_axis(points: np.ndarray, pairs: np.ndarray | Sequence[tuple[int, int]]) -> MirrorAxis:
    """The mirror line minimising ``Σ ‖R(points[i]) − points[j]‖²`` over ``pairs`` (i, j).

    ``points`` ``(k, 2)``; ``pairs`` ``(m, 2)`` indices into it, each unordered pair once
    (``(i, i)`` for a point that is its own twin). Closed form, see the module docstring.
    """
    pts = np.asarray(points, dtype=np.float64)
    idx = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise SenmpError(f"points must be an array (k, 2), got shape {tuple(pts.shape)}")
    if idx.shape[0] < 1:
        raise SenmpError("a mirror axis needs at least one pair of points")
    if idx.min() < 0 or idx.max() >= pts.shape[0]:
        raise SenmpError(f"a pair index is outside the {pts.shape[0]} points")
    if not np.isfinite(pts[idx]).all():
        raise SenmpError("a paired point is not finite")
    p, q = pts[idx[:, 0]], pts[idx[:, 1]]
    centre = (p.mean(axis=0) + q.mean(axis=0)) / 2.0
    zp = (p[:, 0] - centre[0]) + 1j * (p[:, 1] - centre[1])
    zq = (q[:, 0] - centre[0]) + 1j * (q[:, 1] - centre[1])
    s = complex((zp * zq).sum())
    spread = float((np.abs(zp) ** 2 + np.abs(zq) ** 2).sum()) / 2.0
    determined = abs(s) > _DETERMINED * spread
    angle = (0.5 * math.atan2(s.imag, s.real)) % math.pi if determined else 0.0
    if angle >= math.pi:  # rounding of the modulo
        angle = 0.0
    residuals = np.linalg.norm(reflect(p, centre, angle) - q, axis=1)
    scale = math.sqrt(spread / idx.shape[0])
    return MirrorAxis(point=centre, angle=angle, residuals=residuals, scale=scale,
                      determined=determined)


def axis_segment(axis: MirrorAxis, points: np.ndarray, margin: float = 0.1) -> np.ndarray:
    """Endpoints ``(2, 2)`` of the axis segment to draw over ``points``.

    The segment spans the projections of ``points`` onto the axis, extended by ``margin`` of
    its length at both ends (by ``margin`` × :attr:`MirrorAxis.scale` when all project to one
    spot).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] < 1 or not np.isfinite(pts).all():
        raise SenmpError("the axis segment needs at least one finite point")
    u = axis.direction
    t = (pts - axis.point) @ u
    lo, hi = float(t.min()), float(t.max())
    pad = margin * (hi - lo) if hi > lo else margin * axis.scale
    return np.stack([axis.point + (lo - pad) * u, axis.point + (hi + pad) * u])


# -- the robot's twins ---------------------------------------------------------------------------


def pairs_by_angle(angles: Sequence[float] | np.ndarray, start: int = 0) -> list[tuple[int, int]]:
    """Mirror pairs within one group of sensors given their mounting angles (rad, 0 ahead).

    The sensor at angle a pairs with the one at −a (itself when a is 0 or π); a sensor without
    a twin is left out. Indices are ``start + position in the group``.
    """
    a = np.asarray(angles, dtype=np.float64)
    out = []
    for i in range(a.size):
        for j in range(i, a.size):
            gap = math.remainder(a[i] + a[j], 2 * math.pi)
            if abs(gap) < _SAME_ANGLE:
                out.append((start + i, start + j))
                break
    return out


def output_pairs(n_outputs: int, start: int) -> list[tuple[int, int]]:
    """Left-wheel outputs paired with right-wheel ones (§7.3.2; ``wheel_commands``).

    Two outputs drive the left and the right wheel: (0, 1). Four drive them as differences
    ``left = y0 − y1``, ``right = y2 − y3``: (0, 2) and (1, 3).
    """
    if n_outputs == 2:
        return [(start, start + 1)]
    if n_outputs == 4:
        return [(start, start + 2), (start + 1, start + 3)]
    raise SenmpError(f"the wheels are driven by 2 or 4 outputs, not {n_outputs}")


def robot_input_groups(sonarcount: int, bumpers: int) -> list[np.ndarray]:
    """Mounting angles of the robot's sensory inputs in the network's order, one array per
    sensor kind: the front sonars (rightmost first), then the bumpers (sector midpoints)."""
    from senmp.tasks.navigation.robot import bumper_sectors, sonar_angles

    return [sonar_angles(sonarcount), bumper_sectors(bumpers).mean(axis=1)]


def navigation_pairs(spec: NetworkSpec,
                     input_groups: Sequence[Sequence[float] | np.ndarray]) -> np.ndarray:
    """The mirror pairs ``(m, 2)`` of a navigation network's input and output neurons.

    ``input_groups`` are the mounting angles of the sensory inputs in order, one sequence per
    sensor kind (:func:`robot_input_groups`); they must cover the ``n_sensory`` inputs. Bias and
    hidden neurons are not paired.
    """
    sizes = [len(g) for g in input_groups]
    if sum(sizes) != spec.n_sensory:
        raise SenmpError(f"the sensor groups name {sum(sizes)} inputs, the network has "
                         f"{spec.n_sensory}")
    pairs: list[tuple[int, int]] = []
    start = 0
    for group in input_groups:
        pairs += pairs_by_angle(group, start)
        start += len(group)
    pairs += output_pairs(spec.n_outputs, spec.output_slice.start)
    return np.array(pairs, dtype=np.int64)


def ensemble_symmetry(population: np.ndarray, pairs: np.ndarray) -> MirrorAxis:
    """The mirror axis of an ensemble's cluster means (centres of gravity) over ``pairs``."""
    return mirror_axis(centre_of_gravity(population), pairs)


def config_pairs(config: Config, spec: NetworkSpec) -> np.ndarray:
    """The mirror pairs of a ``<robotserver>`` experiment's network: its sonars and bumpers
    (:func:`robot_input_groups`) and its wheel outputs."""
    system = config.system
    if not isinstance(system, RobotServerConfig):
        raise SenmpError(f"the symmetry axis is for navigation ensembles, not <{system.tag}>")
    return navigation_pairs(spec, robot_input_groups(system.sonarcount, system.bumpers))


def symmetry_by_generation(ensembles: np.ndarray, pairs: np.ndarray,
                           generations: Sequence[int] | None = None) -> dict[int, MirrorAxis]:
    """The mirror axis of each listed generation (1-based) of a run's ensembles ``(G, N, n, 6)``;
    by default the first and the last (Fig. 46: generation 1 and the end of the run)."""
    count = len(ensembles)
    if count < 1:
        raise SenmpError("the run has no generations")
    wanted = [1, count] if generations is None else list(generations)
    bad = [g for g in wanted if not 1 <= g <= count]
    if bad:
        raise SenmpError(f"generation {bad[0]} is outside the run's 1..{count}")
    return {g: ensemble_symmetry(np.asarray(ensembles[g - 1]), pairs)
            for g in dict.fromkeys(wanted)}


def symmetry_entries(runs: Sequence[Any]) -> list[dict[str, Any]]:
    """Fig. 46's figures of merit of each run (a :class:`~senmp.run.records.RunRecord`):
    the mirror axis of generation 1 and of the last, one entry each."""
    entries = []
    for record in runs:
        pairs = config_pairs(record.config, record.spec)
        last = min(len(record.ensembles), len(record.fitness))
        for gen in dict.fromkeys([1, last]):
            pop = np.asarray(record.ensembles[gen - 1], dtype=np.float64)
            axis = ensemble_symmetry(pop, pairs)
            s = axis.summary()
            entries.append({"seed": record.summary.get("seed", record.path.name),
                            "generation": gen, "pairs": len(pairs),
                            "angle_deg": s["angle_deg"], "mean_residual": axis.mean_residual,
                            "relative_residual": s["relative_residual"],
                            "axis_determined": axis.determined})
    return entries
