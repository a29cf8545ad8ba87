"""Compiled geometry of the simulator: sonar ray casting, motion, collisions and contacts.

A world is a float64 array ``segs`` ``(S, 4)`` of wall segments ``x0, y0, x1, y1`` (metres).
Every kernel works on a *local list*: the indices of the segments near the robot, refreshed
whenever the robot has moved more than :data:`CULL_MARGIN` from where it was last taken, so a
large map costs no more per step than a small one.

The robot is a disc. A motion step is split into sub-steps of at most :data:`MAX_SUBSTEP`; a
sub-step that would bring the disc into a wall is pushed back out along the wall's normal, which
stops the motion into the wall and keeps the motion along it (thesis §7.3).

A contact begins (an *onset*, counted by eq. 7.1) when the disc touches a wall, and ends only
when the disc is :data:`RELEASE` clear of every wall again (**D**): scraping along a wall with
sub-millimetre separations is one contact, not dozens.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MAX_SUBSTEP = 0.05  # m; well below the robot's radius, so no wall can be crossed in one
CONTACT_TOL = 1e-6  # m; a disc this close to a wall touches it
RELEASE = 0.01  # m; a contact ends once the disc is this far clear of every wall (**D**)
CULL_MARGIN = 0.5  # m
PUSH_SKIN = 1e-12  # m; pushed-out discs sit this far outside the wall
TWO_PI = 2.0 * math.pi


def in_rectangle(rect: tuple[float, float, float, float] | None, x: float, y: float) -> bool:
    """Whether (x, y) lies in the rectangle ``(x0, y0, x1, y1)``, edges included; never in
    ``None`` (no goal)."""
    if rect is None:
        return False
    x0, y0, x1, y1 = rect
    return x0 <= x <= x1 and y0 <= y <= y1


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """``a`` wrapped into [−π, π)."""
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@njit(cache=True)
def ray_segment(ox, oy, dx, dy, x0, y0, x1, y1):
    """Distance along the unit ray ``o + t·d`` (t ≥ 0) to segment ``(x0, y0)–(x1, y1)``, or
    ``inf``. A ray parallel to the segment never hits it."""
    ex = x1 - x0
    ey = y1 - y0
    den = dx * ey - dy * ex
    if den == 0.0:
        return np.inf
    wx = x0 - ox
    wy = y0 - oy
    t = (wx * ey - wy * ex) / den
    u = (wx * dy - wy * dx) / den
    if t >= 0.0 and 0.0 <= u <= 1.0:
        return t
    return np.inf


@njit(cache=True)
def closest_point(px, py, x0, y0, x1, y1):
    """The point of segment ``(x0, y0)–(x1, y1)`` nearest to ``(px, py)``."""
    ex = x1 - x0
    ey = y1 - y0
    length2 = ex * ex + ey * ey
    u = 0.0
    if length2 > 0.0:
        u = ((px - x0) * ex + (py - y0) * ey) / length2
        u = min(1.0, max(0.0, u))
    return x0 + u * ex, y0 + u * ey


@njit(cache=True)
def min_distance(px, py, segs, local, n_local):
    """Distance from ``(px, py)`` to the nearest segment of the local list (``inf`` if none),
    and that segment's index (−1 if none)."""
    best = np.inf
    best_s = -1
    for j in range(n_local):
        s = local[j]
        cx, cy = closest_point(px, py, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
        d2 = (px - cx) ** 2 + (py - cy) ** 2
        if d2 < best:
            best = d2
            best_s = s
    return math.sqrt(best), best_s


@njit(cache=True)
def refresh_local(px, py, segs, radius, local):
    """Fill ``local`` with the indices of segments within ``radius`` of ``(px, py)``."""
    n = 0
    r2 = radius * radius
    for s in range(segs.shape[0]):
        cx, cy = closest_point(px, py, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
        if (px - cx) ** 2 + (py - cy) ** 2 <= r2:
            local[n] = s
            n += 1
    return n


@njit(cache=True)
def ensure_local(px, py, segs, reach, cull, local, nloc):
    """Refresh the local list if the robot left the disc of :data:`CULL_MARGIN` around the
    point it was taken at. ``cull`` = ``[x, y, valid]``; ``nloc[0]`` the list's length.
    Afterwards the list holds every segment within ``reach`` of the robot."""
    if cull[2] == 0.0 or (px - cull[0]) ** 2 + (py - cull[1]) ** 2 > CULL_MARGIN * CULL_MARGIN:
        nloc[0] = refresh_local(px, py, segs, reach + CULL_MARGIN, local)
        cull[0] = px
        cull[1] = py
        cull[2] = 1.0


@njit(cache=True)
def sonar_scan(x, y, heading, segs, local, n_local, angles, offsets, radius, max_range, out):
    """Sonar distances (m) into ``out``: sonar ``i`` sits on the rim at ``angles[i]`` and
    reads the nearest hit of its cone's rays (``offsets`` around its axis), at most
    ``max_range`` (no echo)."""
    for i in range(angles.shape[0]):
        a = heading + angles[i]
        sx = x + radius * math.cos(a)
        sy = y + radius * math.sin(a)
        best = max_range
        for r in range(offsets.shape[0]):
            b = a + offsets[r]
            dx = math.cos(b)
            dy = math.sin(b)
            for j in range(n_local):
                s = local[j]
                t = ray_segment(sx, sy, dx, dy, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
                if t < best:
                    best = t
        out[i] = best


@njit(cache=True)
def sonar_scan_specular(x, y, heading, segs, local, n_local, angles, offsets, radius, max_range,
                        cos_critical, out):
    """:func:`sonar_scan` with specular reflection (thesis §7.3.3; docs/navigation.md): a ray
    whose nearest wall it meets more than the critical angle from the wall's normal
    (``|cos| < cos_critical`` of the angle between the ray and the normal) is reflected away
    and returns no echo, so a sonar whose every ray does so reads ``max_range``."""
    for i in range(angles.shape[0]):
        a = heading + angles[i]
        sx = x + radius * math.cos(a)
        sy = y + radius * math.sin(a)
        best = max_range
        for r in range(offsets.shape[0]):
            b = a + offsets[r]
            dx = math.cos(b)
            dy = math.sin(b)
            near = np.inf
            near_s = -1
            for j in range(n_local):
                s = local[j]
                t = ray_segment(sx, sy, dx, dy, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
                if t < near:
                    near = t
                    near_s = s
            if near < best:
                ex = segs[near_s, 2] - segs[near_s, 0]
                ey = segs[near_s, 3] - segs[near_s, 1]
                # |cos| of the angle between the ray and the wall's normal
                if abs(dx * ey - dy * ex) >= cos_critical * math.hypot(ex, ey):
                    best = near
        out[i] = best


@njit(cache=True)
def corrupt_readings(distances, draws, noise, dropout, max_range):
    """Sonar noise and dropouts (thesis §7.3.3) on the readings ``distances`` (m), in place:
    ``draws`` ``(n, 2)`` holds a standard normal and a uniform [0, 1) number per sonar. A
    reading is lost (no echo: ``max_range``) when its uniform is below ``dropout``; an echo
    gets ``noise · normal`` added, kept within ``[0, max_range]``."""
    for i in range(distances.shape[0]):
        if draws[i, 1] < dropout:
            distances[i] = max_range
        elif distances[i] < max_range:
            d = distances[i] + noise * draws[i, 0]
            distances[i] = min(max_range, max(0.0, d))


@njit(cache=True)
def cap_speed(left, right, limit):
    """Wheel speeds scaled down so that neither exceeds ``limit`` (m/s), keeping their ratio
    and so the curvature of the path (**D**); unchanged within the limit or with ``limit`` 0."""
    top = max(abs(left), abs(right))
    if limit <= 0.0 or top <= limit:
        return left, right
    scale = limit / top
    return left * scale, right * scale


@njit(cache=True)
def delay_command(pending, left, right):
    """Command latency: ``pending`` ``(k, 2)`` holds the commands not yet obeyed, oldest first;
    returns the oldest and queues ``(left, right)``, so a command is obeyed exactly ``k``
    control steps after it was computed (at once when ``k`` is 0)."""
    k = pending.shape[0]
    if k == 0:
        return left, right
    out_left = pending[0, 0]
    out_right = pending[0, 1]
    for j in range(k - 1):
        pending[j, 0] = pending[j + 1, 0]
        pending[j, 1] = pending[j + 1, 1]
    pending[k - 1, 0] = left
    pending[k - 1, 1] = right
    return out_left, out_right


@njit(cache=True)
def resolve(x, y, nx, ny, segs, local, n_local, radius):
    """Where a disc at ``(x, y)`` that is asked to move to ``(nx, ny)`` ends: pushed out of
    each wall it would enter along that wall's normal; back at ``(x, y)`` if that fails
    (a wedge too tight to settle in)."""
    for _ in range(8):
        d, s = min_distance(nx, ny, segs, local, n_local)
        if d >= radius:
            return nx, ny
        if d < 1e-12:
            return x, y
        cx, cy = closest_point(nx, ny, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
        scale = (radius + PUSH_SKIN) / d
        nx = cx + (nx - cx) * scale
        ny = cy + (ny - cy) * scale
    d, s = min_distance(nx, ny, segs, local, n_local)
    if d >= radius - 1e-9:
        return nx, ny
    return x, y


@njit(cache=True)
def in_sector(angle, low, high):
    for a in (angle, angle + TWO_PI, angle - TWO_PI):
        if low - 1e-9 <= a <= high + 1e-9:
            return True
    return False


@njit(cache=True)
def contact_scan(x, y, heading, segs, local, n_local, radius, sectors, bumpers):
    """Whether the disc touches a wall; sets ``bumpers[k] = 1`` for each bumper whose sector
    holds a contact point (bumpers already set stay set)."""
    touching = False
    lim = (radius + CONTACT_TOL) ** 2
    for j in range(n_local):
        s = local[j]
        cx, cy = closest_point(x, y, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
        if (x - cx) ** 2 + (y - cy) ** 2 <= lim:
            touching = True
            rel = wrap_angle(math.atan2(cy - y, cx - x) - heading)
            for k in range(sectors.shape[0]):
                if in_sector(rel, sectors[k, 0], sectors[k, 1]):
                    bumpers[k] = 1.0
    return touching


@njit(cache=True)
def drive(pose, left, right, dt, wheel_base, radius, reach, segs, cull, local, nloc,
          sectors, bumpers, flags):
    """Advance the robot ``pose = [x, y, heading]`` by ``dt`` seconds at wheel speeds
    ``left``, ``right`` (m/s), exact arcs per sub-step, walls stopping the motion into them.

    ``bumpers`` ends holding every bumper pressed during the period; ``flags[0]`` is 1 while in
    contact (from touching until :data:`RELEASE` clear), ``flags[1]`` counts contact onsets
    (checked per sub-step). Returns the number of onsets in this period.
    """
    v = 0.5 * (left + right)
    w = (right - left) / wheel_base
    n_sub = max(1, int(math.ceil(abs(v) * dt / MAX_SUBSTEP)))
    h = dt / n_sub
    bumpers[:] = 0.0
    onsets = 0
    for _ in range(n_sub):
        ensure_local(pose[0], pose[1], segs, reach, cull, local, nloc)
        th = pose[2]
        if abs(w * h) < 1e-12:
            dx = v * h * math.cos(th)
            dy = v * h * math.sin(th)
        else:
            k = v / w
            dx = k * (math.sin(th + w * h) - math.sin(th))
            dy = -k * (math.cos(th + w * h) - math.cos(th))
        pose[2] = wrap_angle(th + w * h)
        nx, ny = resolve(pose[0], pose[1], pose[0] + dx, pose[1] + dy, segs, local, nloc[0],
                         radius)
        pose[0] = nx
        pose[1] = ny
        touching = contact_scan(nx, ny, pose[2], segs, local, nloc[0], radius, sectors, bumpers)
        if touching:
            if flags[0] == 0:
                onsets += 1
            flags[0] = 1
        elif flags[0] == 1:
            clear, _ = min_distance(nx, ny, segs, local, nloc[0])
            if clear > radius + RELEASE:
                flags[0] = 0
    flags[1] += onsets
    return onsets


@njit(cache=True)
def normalise(distances, saturation, close_high, out, offset):
    """Network inputs ``out[offset:offset+len]`` from sonar distances (docs/decisions.md)."""
    for i in range(distances.shape[0]):
        d = distances[i]
        if d >= saturation:
            out[offset + i] = 0.0 if close_high else 1.0
        else:
            out[offset + i] = d / saturation


@njit(cache=True)
def proximity(distances, ir_range, contact, out, offset):
    """Infrared inputs ``out[offset:offset+len]`` from distances (m): ``contact / d``, 1 within
    ``contact`` of the rim, 0 at ``ir_range`` and beyond (no reflection) (docs/decisions.md)."""
    for i in range(distances.shape[0]):
        d = distances[i]
        if d >= ir_range:
            out[offset + i] = 0.0
        elif d <= contact:
            out[offset + i] = 1.0
        else:
            out[offset + i] = contact / d


def segment_distance(px: float, py: float, segs: np.ndarray) -> np.ndarray:
    """Distances from a point to every segment (NumPy; for loaders and checks)."""
    p = np.array([px, py])
    a, b = segs[:, 0:2], segs[:, 2:4]
    e = b - a
    length2 = np.einsum("ij,ij->i", e, e)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(length2 > 0, np.einsum("ij,ij->i", p - a, e) / length2, 0.0)
    u = np.clip(u, 0.0, 1.0)
    c = a + u[:, None] * e
    return np.hypot(*(p - c).T)
