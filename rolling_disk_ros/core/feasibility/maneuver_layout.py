"""
Maneuvers from one start pose to many goals, laid out on arrays for the reachability search.

For one start pose and P goals, :func:`plan_maneuvers` lays out the paper's three-phase
maneuver to each goal (section III: steer in place to the path, roll the shortest geodesic,
steer in place to the goal heading) as the planner would: each goal projected onto M, the
geodesic sampled at :data:`ROLL_SAMPLES` + 1 equal arc-length steps (on a plane, where the loads
peak at the roll's ends and its switch, :data:`PLANE_ROLL_SAMPLES` + 1) with its unit tangents,
and the steering angles of phases 1 and 3. The geodesics come from the surface
(:func:`~rolling_disk_ros.core.geodesics.shortest_geodesic`); on a plane and a sphere (either
side) they are computed for all goals at once from their closed forms, elsewhere goal by goal
(:mod:`rolling_disk_ros.core.feasibility.goal_pool`: the numerical solver takes 0.1 s or more per
goal, ``progress`` reports them). :func:`~rolling_disk_ros.core.feasibility.reachability.reach`
searches the phase times of the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import MAX_COORDINATE
from rolling_disk_ros.core.feasibility.goal_pool import plan_each, Progress
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.planning.maneuver import LENGTH_TOLERANCE, project_pose, \
    SURFACE_TOLERANCE
from rolling_disk_ros.core.surfaces import InsideSurface, PARALLEL_TOLERANCE, Plane, Sphere, \
    Surface

#: Samples of the rolling phase at equal arc-length steps (even, so that the switch at L / 2 is
#: one of them).
ROLL_SAMPLES = 64
#: The same on a plane: the start, the switch and the end are where the loads peak.
PLANE_ROLL_SAMPLES = 2


@dataclass(frozen=True, eq=False)
class Maneuvers:
    """
    Maneuvers from one start pose to P goals, laid out for the reachability search.

    :func:`~rolling_disk_ros.core.feasibility.reachability.reach` takes them.

    Attributes
    ----------
    start_position, start_heading, start_normal : ndarray, shape (3,)
        The start pose on M and n there.
    goal_positions, goal_headings, goal_normals : ndarray, shape (P, 3)
        The goals on M with their unit tangent headings and normals (NaN where ``reasons``
        says why there is no maneuver).
    lengths : ndarray, shape (P,)
        Geodesic lengths L [m] (0 for a goal at the start).
    path_points, path_tangents : ndarray, shape (P, K + 1, 3)
        The geodesics at the arc lengths L j / K and their unit tangents (K =
        :data:`ROLL_SAMPLES`, on a plane :data:`PLANE_ROLL_SAMPLES`).
    start_turns, end_turns : ndarray, shape (P,)
        Steering angles of phases 1 and 3 [rad] (0: the phase is left out).
    reasons : list of str
        '' where the maneuver exists, else why not (one line).

    """

    start_position: np.ndarray
    start_heading: np.ndarray
    start_normal: np.ndarray
    goal_positions: np.ndarray
    goal_headings: np.ndarray
    goal_normals: np.ndarray
    lengths: np.ndarray
    path_points: np.ndarray
    path_tangents: np.ndarray
    start_turns: np.ndarray
    end_turns: np.ndarray
    reasons: List[str]


def _dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum('...i,...i->...', a, b)


def _steering_angles(a: np.ndarray, b: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Signed angles [rad] turning tangents ``a`` into ``b`` about ``n`` (shapes (..., 3))."""
    return np.arctan2(_dots(n, np.cross(a, b)), _dots(a, b))


def _tangent_guess(surface: Surface, p: np.ndarray) -> np.ndarray:
    """Return a heading with a tangent part at p: the axis least aligned with grad phi."""
    with np.errstate(all='ignore'):
        g = np.abs(np.nan_to_num(surface.gradient(p)))
    return np.eye(3)[int(np.argmin(g))]


def plan_maneuvers(surface: Surface, start_position: Sequence[float],
                   start_heading: Sequence[float], goals: np.ndarray,
                   goal_heading: Optional[Sequence[float]] = None,
                   surface_tolerance: float = SURFACE_TOLERANCE,
                   progress: Optional[Progress] = None, jobs: int = 1) -> Maneuvers:
    """
    Lay out the maneuvers from one start pose to many goal points.

    Parameters
    ----------
    surface : Surface
        The surface M.
    start_position, start_heading : array_like, shape (3,)
        The start pose, as for :func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver`.
    goals : array_like, shape (P, 3)
        Goal points (projected onto M within ``surface_tolerance``; a NaN row has no
        maneuver).
    goal_heading : array_like, shape (3,), optional
        One heading for every goal, projected onto each goal's tangent plane. None (default):
        arrive along the geodesic, so phase 3 is left out.
    surface_tolerance : float
        As for :func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver`.
    progress : callable, optional
        ``progress(done, total)`` after each goal, where the geodesics are found goal by goal.
    jobs : int
        Processes that find those geodesics (forked; 1: in this process).

    Raises
    ------
    PlanningError
        An invalid start pose (a goal that cannot be planned has its reason instead).

    """
    x0, gamma0 = project_pose(surface, start_position, start_heading, 'start', surface_tolerance)
    goals = np.asarray(goals, dtype=float).reshape(-1, 3)
    geometry = surface.outside if isinstance(surface, InsideSurface) else surface
    heading = None if goal_heading is None else np.asarray(goal_heading, dtype=float)
    if isinstance(geometry, (Plane, Sphere)):
        fields = _closed_form_maneuvers(surface, geometry, x0, gamma0, goals, heading,
                                        surface_tolerance)
    else:
        fields = _maneuvers_one_by_one(surface, x0, gamma0, goals, heading, surface_tolerance,
                                       progress, jobs)
    return Maneuvers(x0, gamma0, surface.normal(x0), *fields)


def _empty(count: int, samples: int = ROLL_SAMPLES) -> Tuple[np.ndarray, ...]:
    nan3 = np.full((count, 3), np.nan)
    path = np.full((count, samples + 1, 3), np.nan)
    return (nan3, nan3.copy(), nan3.copy(), np.full(count, np.nan), path, path.copy(),
            np.zeros(count), np.zeros(count))


def _finish(surface: Surface, x0: np.ndarray, gamma0: np.ndarray, xf: np.ndarray,
            gammaf: np.ndarray, lengths: np.ndarray, tangents: np.ndarray,
            heading_given: bool) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Goal headings and normals, phase 1 and phase 3 angles (as the planner takes them)."""
    nf = surface.normal(xf)
    n0 = surface.normal(x0)
    rolls = lengths > LENGTH_TOLERANCE
    if not heading_given:
        gammaf = np.where(rolls[:, None], tangents[:, -1], gamma0)
    first = np.where(rolls[:, None], tangents[:, 0], gammaf)
    start_turns = _steering_angles(gamma0, first, n0)
    end_turns = np.where(rolls, _steering_angles(tangents[:, -1], gammaf, nf), 0.0)
    return gammaf, nf, start_turns, end_turns


def _closed_form_maneuvers(surface: Surface, geometry: Surface, x0: np.ndarray,
                           gamma0: np.ndarray, goals: np.ndarray, heading: Optional[np.ndarray],
                           surface_tolerance: float) -> tuple:
    """Lay out the plane's segments or the sphere's great circles for all goals at once."""
    count = len(goals)
    reasons = ['' for _ in range(count)]
    samples = PLANE_ROLL_SAMPLES if isinstance(geometry, Plane) else ROLL_SAMPLES
    fraction = np.linspace(0.0, 1.0, samples + 1)
    finite = np.all(np.isfinite(goals), axis=1)
    with np.errstate(all='ignore'):
        if isinstance(geometry, Plane):
            xf = goals - geometry.phi(goals)[:, None] * geometry.unit_normal
            delta = xf - x0
            lengths = np.linalg.norm(delta, axis=1)
            tangents = np.where(lengths[:, None] > 0.0, delta / lengths[:, None], gamma0)
            points = x0 + fraction[None, :, None] * delta[:, None]
            path_tangents = np.broadcast_to(tangents[:, None], points.shape).copy()
        else:
            d = goals - geometry.center
            rho = np.linalg.norm(d, axis=1)
            xf = geometry.center + d * (geometry.radius / rho[:, None])
            n0 = (x0 - geometry.center) / geometry.radius
            nf = (xf - geometry.center) / geometry.radius
            cross = np.cross(n0, nf)
            sine = np.linalg.norm(cross, axis=1)
            theta = np.arctan2(sine, nf @ n0)
            along = np.cross(n0, gamma0 - float(gamma0 @ n0) * n0)
            sigma = np.where((sine > PARALLEL_TOLERANCE)[:, None], cross / sine[:, None],
                             along / np.linalg.norm(along))
            gamma1 = np.cross(sigma, n0)
            angles = theta[:, None] * fraction
            cos, sin = np.cos(angles)[..., None], np.sin(angles)[..., None]
            points = geometry.center + geometry.radius * (cos * n0 + sin * gamma1[:, None])
            path_tangents = -sin * n0 + cos * gamma1[:, None]
            path_tangents[:, -1] = np.where((sine > PARALLEL_TOLERANCE)[:, None],
                                            np.cross(sigma, nf), path_tangents[:, -1])
            lengths = geometry.radius * theta
            finite &= rho > 0.0
        off = np.linalg.norm(xf - goals, axis=1)
    for i in np.flatnonzero(~finite | ~(off <= surface_tolerance)
                            | ~np.all(np.abs(xf) <= MAX_COORDINATE, axis=1)):
        reasons[i] = _goal_reason(surface, goals[i], surface_tolerance)
    lengths = np.where(lengths > LENGTH_TOLERANCE, lengths, 0.0)
    gammaf = np.full((count, 3), np.nan)
    if heading is not None:
        for i in np.flatnonzero([not r for r in reasons]):
            try:
                gammaf[i] = project_pose(surface, xf[i], heading, 'goal', surface_tolerance)[1]
            except PlanningError as error:
                reasons[i] = str(error)
    bad = np.array([bool(r) for r in reasons], dtype=bool)
    gammaf, nf, start_turns, end_turns = _finish(surface, x0, gamma0, xf, gammaf, lengths,
                                                 path_tangents, heading is not None)
    fields = [xf, gammaf, nf, lengths, points, path_tangents, start_turns, end_turns]
    for field, blank in zip(fields, _empty(count, samples)):
        field[bad] = blank[bad]
    return (*fields, reasons)


def _goal_reason(surface: Surface, goal: np.ndarray, surface_tolerance: float) -> str:
    """Why the goal cannot be projected (the planner's own message)."""
    try:
        project_pose(surface, goal, _tangent_guess(surface, goal), 'goal', surface_tolerance)
    except PlanningError as error:
        return str(error)
    return f'goal {goal.tolist()} is off the domain of the {surface.kind}'


def _one_goal(surface: Surface, x0: np.ndarray, gamma0: np.ndarray, goal: np.ndarray,
              heading: Optional[np.ndarray], surface_tolerance: float) -> tuple:
    """Project one goal and find its geodesic: (xf, gammaf, L, points, tangents, reason)."""
    try:
        if not np.all(np.isfinite(goal)):
            raise PlanningError('no point of the surface here (off its domain)')
        xf, gammaf = project_pose(
            surface, goal, _tangent_guess(surface, goal) if heading is None else heading,
            'goal', surface_tolerance)
        path = shortest_geodesic(surface, x0, xf, gamma0, ROLL_SAMPLES + 1)
    except PlanningError as error:
        return None, None, 0.0, None, None, str(error)
    if not path.length > LENGTH_TOLERANCE:
        return xf, gammaf, 0.0, None, None, ''
    tangents = np.array(path.tangents)
    tangents[0], tangents[-1] = path.start_tangent, path.end_tangent
    return xf, gammaf, path.length, path.points, tangents, ''


def _maneuvers_one_by_one(surface: Surface, x0: np.ndarray, gamma0: np.ndarray,
                          goals: np.ndarray, heading: Optional[np.ndarray],
                          surface_tolerance: float, progress: Optional[Progress],
                          jobs: int) -> tuple:
    """Goal by goal, with the surface's own (closed-form or numerical) shortest geodesic."""
    count = len(goals)
    xf, gammaf, nf, lengths, points, tangents, start_turns, end_turns = _empty(count)
    reasons = ['' for _ in range(count)]

    def plan_one(i: int) -> tuple:
        return _one_goal(surface, x0, gamma0, goals[i], heading, surface_tolerance)

    planned = plan_each(plan_one, count, progress, jobs)
    for i, (x, h, length, p, t, reason) in enumerate(planned):
        reasons[i] = reason
        if not reason:
            xf[i], gammaf[i], lengths[i] = x, h, length
            if length > 0.0:
                points[i], tangents[i] = p, t
    ok = np.array([not r for r in reasons], dtype=bool)
    if ok.any():
        gammaf[ok], nf[ok], start_turns[ok], end_turns[ok] = _finish(
            surface, x0, gamma0, xf[ok], gammaf[ok], lengths[ok], tangents[ok],
            heading is not None)
    return xf, gammaf, nf, lengths, points, tangents, start_turns, end_turns, reasons
