"""
Reachability: ``phase_time: auto`` for many goals at once, on arrays of maneuvers.

For one start pose and many goals, :func:`plan_maneuvers` lays out the paper's three-phase
maneuver to each goal (section III: steer in place to the path, roll the shortest geodesic,
steer in place to the goal heading) and :func:`reach` finds, for all of them at once, the
shortest phase time T whose plan keeps a margin on every limit of the robot
(:mod:`rolling_disk_ros.core.robot.actuation`) and stays within the planner's motion limits
(T >= T_min, the closed form of
:func:`~rolling_disk_ros.core.feasibility.phase_time.motion_limited_phase_time`:
T_min = max(2 L / (r max_roll_rate), 2 |a| / max_steer_rate, 2 sqrt(theta / max_acceleration))
over the roll L / r and the turns a, theta the largest angle), or why none does. It is the
search of
:func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time` (the same
brackets, bisection and check points, and the same time scaling: rates scale with 1 / T,
accelerations with 1 / T^2), run on every maneuver still searching at each step, with the plan's
loads evaluated where they peak instead of on an integrated trajectory:

- steering in place at a point x by an angle a (w_r = 0, so a_t = 0): the magnet needs
  max(F_hold(x), 0) and the wheel holds -m r (g . gamma) as gamma sweeps the angle, both
  independent of T (the largest |g . gamma| over the sweep is found exactly, g . gamma being
  A cos theta + B sin theta); the steering torque I_s u2 + (2/3) mu F_c a_patch sgn_e(w_s) is
  monotone within each half of the bang-bang profile (9) and largest at the switch, with
  |u2| = 4 |a| / T^2 and |w_s| = 2 |a| / T;
- rolling the geodesic of length L (u2 = w_s = 0, so no steering torque): at
  :data:`ROLL_SAMPLES` + 1 points at equal arc-length steps s_j (on a plane, where the loads are
  monotone in each half of the roll, at its ends and its switch: :data:`PLANE_ROLL_SAMPLES`),
  where the profile (9) gives the speed v_j = (2 L / T) sqrt(2 min(s_j, L - s_j) / L) and the
  tangential acceleration a = +-4 L / T^2 (both signs at the switch s = L / 2). There a_t = a
  gamma with gamma tangent and unit, so the bridge's F_req, F_c and tau_roll
  (:mod:`rolling_disk_ros.core.robot.actuation`) need only the scalars g . n, g . gamma, |g_t|^2
  and kappa_n of each point: |a_t - g_t|^2 = a^2 - 2 a (g . gamma) + |g_t|^2. At rest (the T ->
  infinity limit) the same points and the steering sweeps give the static margin.

On a plane the loads are monotone between those instants, so the margins are exact; on curved
surfaces they are exact to the arc-length sampling (a scalar plan sampled 200 times per phase
agrees to about 1e-4 in the margin, see test/test_reachability.py). The geodesics come from the
surface (:func:`~rolling_disk_ros.core.geodesics.shortest_geodesic`, sampled at the same
arc lengths); on a plane and a sphere (either side) they are computed for all goals at once from
their closed forms, elsewhere goal by goal (the numerical solver takes 0.1 s or more per goal:
``progress`` reports them).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
import math
from multiprocessing import get_context
from typing import Callable, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import DEFAULT_COMMAND_HORIZON, MAX_COORDINATE, MotionLimits
from rolling_disk_ros.core.feasibility.phase_time import CHECK_POINTS, DEFAULT_PLAN_MARGIN, \
    MAX_BRACKET_STEPS, MOTION_LIMIT_SLACK, motion_reason, PHASE_TIME_TOLERANCE, PlanLoad, \
    static_reason
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.planning.maneuver import ANGLE_TOLERANCE, LENGTH_TOLERANCE, \
    PHASE_TIME_RANGE, project_pose, SURFACE_TOLERANCE
from rolling_disk_ros.core.robot.actuation import contact_normal_force, holding_force, \
    limit_margin, rolling_torque, smooth_sign, steering_torque
from rolling_disk_ros.core.robot.parameters import check_number, RobotParameters
from rolling_disk_ros.core.surfaces import InsideSurface, PARALLEL_TOLERANCE, Plane, Sphere, \
    Surface

#: Samples of the rolling phase at equal arc-length steps (even, so that the switch at L / 2 is
#: one of them).
ROLL_SAMPLES = 64
#: The same on a plane: the start, the switch and the end are where the loads peak.
PLANE_ROLL_SAMPLES = 2
#: Maneuvers searched together (bounds the memory: about 10 kB each).
CHUNK = 4096
#: Names of the limits, as :func:`reach` reports the one that binds.
LIMITS = ('magnet', 'wheel torque', 'steer torque')

#: Goals handed to a pool worker at a time.
POOL_CHUNK = 4
#: progress(done, total): called after each goal planned one by one.
Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class Maneuvers:
    """
    Maneuvers from one start pose to P goals, laid out for :func:`reach`.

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


@dataclass(frozen=True, eq=False)
class Reach:
    """
    What :func:`reach` found for each of P maneuvers.

    Attributes
    ----------
    phase_time : ndarray, shape (P,)
        The shortest feasible T [s] (0 for a goal with nothing to do; NaN: unreachable).
    duration : ndarray, shape (P,)
        Phases x T [s] (NaN: unreachable).
    phases : ndarray of int, shape (P,)
        Number of phases of the plan.
    min_margin : ndarray, shape (P,)
        Smallest margin on every limit over the plan at ``phase_time`` (NaN: unreachable).
    adhesion_margin : ndarray, shape (P,)
        Smallest unused fraction of the magnet, 1 - F_need / F_max, over the plan at
        ``phase_time`` (NaN: unreachable).
    hold_margin : ndarray, shape (P,)
        The same at rest anywhere along the maneuver (T -> infinity); NaN without a maneuver.
    peak_magnet_force : ndarray, shape (P,)
        Largest magnet need over the plan at ``phase_time`` [N] (NaN: unreachable).
    limit : list of str
        The limit with the smallest margin (one of :data:`LIMITS`; '' when unreachable).
    reasons : list of str
        '' when reachable, else why not (one line).

    """

    phase_time: np.ndarray
    duration: np.ndarray
    phases: np.ndarray
    min_margin: np.ndarray
    adhesion_margin: np.ndarray
    hold_margin: np.ndarray
    peak_magnet_force: np.ndarray
    limit: List[str]
    reasons: List[str]

    @property
    def reachable(self) -> np.ndarray:
        """Boolean mask of the reachable goals, shape (P,)."""
        return np.array([not r for r in self.reasons], dtype=bool)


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


#: What the pool's workers plan from (set before the pool forks, so nothing is pickled but the
#: goals' indices and the results).
_POOL_TASK: Optional[tuple] = None


def _pool_goal(i: int) -> tuple:
    surface, x0, gamma0, goals, heading, surface_tolerance = _POOL_TASK
    return _one_goal(surface, x0, gamma0, goals[i], heading, surface_tolerance)


def _maneuvers_one_by_one(surface: Surface, x0: np.ndarray, gamma0: np.ndarray,
                          goals: np.ndarray, heading: Optional[np.ndarray],
                          surface_tolerance: float, progress: Optional[Progress],
                          jobs: int) -> tuple:
    """Goal by goal, with the surface's own (closed-form or numerical) shortest geodesic."""
    global _POOL_TASK
    count = len(goals)
    xf, gammaf, nf, lengths, points, tangents, start_turns, end_turns = _empty(count)
    reasons = ['' for _ in range(count)]
    if jobs > 1 and count > 1:
        _POOL_TASK = (surface, x0, gamma0, goals, heading, surface_tolerance)
        try:
            with ProcessPoolExecutor(jobs, mp_context=get_context('fork')) as pool:
                results = pool.map(_pool_goal, range(count), chunksize=POOL_CHUNK)
                planned = _collect(results, progress, count)
        finally:
            _POOL_TASK = None
    else:
        planned = _collect((_one_goal(surface, x0, gamma0, goal, heading, surface_tolerance)
                            for goal in goals), progress, count)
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


def _collect(results: Iterable[tuple], progress: Optional[Progress], count: int) -> List[tuple]:
    planned = []
    for result in results:
        planned.append(result)
        if progress is not None:
            progress(len(planned), count)
    return planned


def _largest_projection(g: np.ndarray, gamma: np.ndarray, n: np.ndarray,
                        angle: np.ndarray) -> np.ndarray:
    """
    Largest |g . gamma(theta)| as gamma turns by ``angle`` about n from ``gamma`` (exact).

    gamma(theta) = cos(theta) gamma + sin(theta) n x gamma, so g . gamma(theta) =
    A cos(theta) + B sin(theta), whose largest magnitude sqrt(A^2 + B^2) is reached at
    theta = atan2(B, A) + k pi; where no such theta lies in the sweep, an end is the largest.
    """
    a = gamma @ g
    b = np.cross(n, gamma) @ g
    low, high = np.minimum(angle, 0.0), np.maximum(angle, 0.0)
    phase = np.arctan2(b, a)
    inside = np.floor((high - phase) / math.pi) >= np.ceil((low - phase) / math.pi)
    ends = np.maximum(np.abs(a), np.abs(a * np.cos(angle) + b * np.sin(angle)))
    return np.where(inside, np.hypot(a, b), ends)


class _Loads:
    """The maneuvers' load model: the T-independent parts once, the rest for any T."""

    def __init__(self, robot: RobotParameters, surface: Surface, maneuvers: Maneuvers,
                 rows: np.ndarray) -> None:
        m, k = maneuvers, maneuvers.path_points.shape[1] - 1
        count = len(rows)
        self.robot = robot
        self.lengths = m.lengths[rows]
        self.rolling = self.lengths > 0.0
        angles = np.stack((m.start_turns[rows], m.end_turns[rows]), axis=1)
        self.turning = np.abs(angles) > ANGLE_TOLERANCE
        self.turn_angles = np.abs(angles)
        self.phases = self.turning.sum(axis=1) + self.rolling
        # Rolling: samples j = 0..K (accelerating up to and at the switch K / 2, decelerating
        # after it), then K / 2 once more, decelerating.
        columns = np.concatenate((np.arange(k + 1), [k // 2]))
        self.signs = np.where(np.arange(k + 2) <= k // 2, 1.0, -1.0)
        self.speed_shape = np.sqrt(2.0 * np.minimum(columns, k - columns) / k)
        roll = self.rolling[:, None, None]
        x = np.where(roll, m.path_points[rows][:, columns], m.start_position)
        headings = np.where(roll, m.path_tangents[rows][:, columns], m.start_heading)
        normals = surface.normal(x)
        self.curvatures = surface.hessian_quadratic(x, headings) \
            / np.linalg.norm(surface.gradient(x), axis=-1)
        self.hold_path = holding_force(robot, normals)
        # The bridge's model along the roll (a_t = a gamma, gamma tangent and unit), in the
        # scalars it needs: |a_t - g_t|^2 = a^2 - 2 a (g . gamma) + |g_t|^2.
        self.gravity_normal = normals @ robot.gravity
        self.gravity_along = headings @ robot.gravity
        self.gravity_tangent2 = np.maximum(
            float(robot.gravity @ robot.gravity) - self.gravity_normal ** 2, 0.0)
        # Steering in place at the start and at the goal: the holding force, the contact force
        # and the largest gravity torque on the wheel over the sweep, none of which depend on T.
        normals = np.stack((np.broadcast_to(m.start_normal, (count, 3)), m.goal_normals[rows]),
                           axis=1)
        from_heading = np.stack((np.broadcast_to(m.start_heading, (count, 3)),
                                 m.path_tangents[rows][:, -1]), axis=1)
        from_heading[:, 1] = np.where(self.rolling[:, None], from_heading[:, 1],
                                      m.start_heading)
        hold_turn = holding_force(robot, normals)
        self.turn_contact = contact_normal_force(robot, normals, 0.0, 0.0,
                                                 np.minimum(hold_turn, robot.max_magnet_force))
        sweep = robot.mass * robot.disk_radius * _largest_projection(
            robot.gravity, from_heading, normals, angles)
        self.turn_need = np.where(self.turning, hold_turn, -np.inf).max(axis=1)
        # At every T: the turns' magnet and wheel, the wheel at rest at the end of the roll.
        end_wheel = np.abs(rolling_torque(robot, headings[:, k], 0.0, 0.0, 0.0))
        self.fixed_wheel = np.maximum(np.where(self.turning, sweep, -np.inf).max(axis=1),
                                      np.where(self.rolling, end_wheel, -np.inf))
        # At rest (T -> infinity), as the static check of the scalar search: every sample.
        rest_wheel = np.where(roll[..., 0],
                              np.abs(rolling_torque(robot, headings, 0.0, 0.0, 0.0)), -np.inf)
        rest_need = np.where(roll[..., 0], self.hold_path, -np.inf)
        # (No path for a turn in place: its margin there is +inf, not that of |-inf|.)
        path_margin = np.where(roll[..., 0], limit_margin(robot, rest_need, rest_wheel, 0.0),
                               np.inf)
        turn_margin = np.where(self.turning, limit_margin(robot, hold_turn, sweep, 0.0), np.inf)
        candidates = np.concatenate((path_margin, turn_margin), axis=1)
        where = np.concatenate((x, np.stack((np.broadcast_to(m.start_position, (count, 3)),
                                             m.goal_positions[rows]), axis=1)), axis=1)
        worst = np.argmin(candidates, axis=1)
        self.static = candidates[np.arange(count), worst]
        self.static_at = where[np.arange(count), worst]
        self.static_need = np.maximum(rest_need.max(axis=1), self.turn_need)
        self.static_wheel = np.maximum(rest_wheel.max(axis=1),
                                       np.where(self.turning, sweep, -np.inf).max(axis=1))

    def evaluate(self, index: np.ndarray, phase_time: np.ndarray) -> Tuple[np.ndarray, ...]:
        """
        Margins of maneuvers ``index`` at phase times ``phase_time`` (both shape (q,)).

        Returns (margin, adhesion margin, peak magnet need [N], binding limit index into
        :data:`LIMITS`), each shape (q,).
        """
        robot = self.robot
        r, m = robot.disk_radius, robot.mass
        t = phase_time[:, None]
        length = self.lengths[index][:, None]
        accel = self.signs * (4.0 * length / (t * t))
        speed = (2.0 * length / t) * self.speed_shape
        g_gamma = self.gravity_along[index]
        centripetal = speed * speed * self.curvatures[index]
        traction = np.sqrt(np.maximum(accel * (accel - 2.0 * g_gamma)
                                      + self.gravity_tangent2[index], 0.0))
        g_n = self.gravity_normal[index]
        need = np.maximum(robot.safety_factor * m * (
            traction / robot.friction_coefficient + g_n + centripetal), self.hold_path[index])
        contact = np.minimum(need, robot.max_magnet_force) - m * (g_n + centripetal)
        wheel = np.abs((robot.wheel_inertia + m * r * r) / r * accel - m * r * g_gamma
                       + robot.rolling_resistance_arm * np.maximum(contact, 0.0)
                       * smooth_sign(speed / r, robot.friction_smoothing_rate))
        rolling = self.rolling[index]
        peak = np.maximum(np.where(rolling, need.max(axis=1), -np.inf), self.turn_need[index])
        wheel_peak = np.maximum(np.where(rolling, wheel.max(axis=1), -np.inf),
                                self.fixed_wheel[index])
        angles = self.turn_angles[index]
        steer = np.abs(steering_torque(robot, 4.0 * angles / (t * t), 2.0 * angles / t,
                                       self.turn_contact[index]))
        steer_peak = np.where(self.turning[index], steer, 0.0).max(axis=1)
        margins = np.stack((1.0 - peak / robot.max_magnet_force,
                            1.0 - wheel_peak / robot.max_wheel_torque,
                            1.0 - steer_peak / robot.max_steer_torque), axis=1)
        return margins.min(axis=1), margins[:, 0], peak, np.argmin(margins, axis=1)


def reach(robot: RobotParameters, surface: Surface, maneuvers: Maneuvers,
          margin: float = DEFAULT_PLAN_MARGIN, initial_phase_time: float = 2.0,
          limits: Optional[MotionLimits] = None,
          command_horizon: float = DEFAULT_COMMAND_HORIZON) -> Reach:
    """
    Find the shortest feasible phase time of every maneuver, or why there is none.

    Parameters
    ----------
    robot : RobotParameters
        The robot (its ``disk_radius`` is the planner's r).
    surface : Surface
        The surface the maneuvers were laid out on.
    maneuvers : Maneuvers
        From :func:`plan_maneuvers`.
    margin : float
        Smallest unused fraction of every limit to keep, in [0, 1) (``phase_time_margin``).
    initial_phase_time : float
        Where the search's brackets start [s], > 0 (as
        :func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`).
    limits : MotionLimits, optional
        The planner's rate and acceleration limits, which the plan at the phase time found
        stays within (as ``phase_time: auto`` does). Default: the planner's defaults.
    command_horizon : float
        A plan longer than this [s] is unreachable (the planner refuses it).

    """
    margin = check_number('margin', margin, 'a number in [0, 1)', lambda v: 0.0 <= v < 1.0)
    t0 = check_number('initial_phase_time', initial_phase_time, 'a finite number > 0 s',
                      lambda v: v > 0.0)
    limits = limits or MotionLimits()
    count = len(maneuvers.reasons)
    reasons = list(maneuvers.reasons)
    phase_time, min_margin, adhesion, hold, peak = (np.full(count, np.nan) for _ in range(5))
    phases = np.zeros(count, dtype=int)
    limit = ['' for _ in range(count)]
    planned = np.flatnonzero([not r for r in reasons])
    for rows in np.array_split(planned, max(1, -(-len(planned) // CHUNK))):
        if not len(rows):
            continue
        loads = _Loads(robot, surface, maneuvers, rows)
        hold[rows] = 1.0 - loads.static_need / robot.max_magnet_force
        phases[rows] = loads.phases
        t_min, binding = _motion_limited(loads, robot.disk_radius, limits)
        found, status = _search(loads, margin, t0, t_min)
        for local in np.flatnonzero(status == _STATIC):
            reasons[rows[local]] = static_reason(robot, PlanLoad(
                0.0, float(loads.static_wheel[local]), 0.0, float(loads.static_need[local]),
                float(loads.static[local]), 0.0, tuple(loads.static_at[local].tolist()), 0),
                margin)
        for local in np.flatnonzero(status == _MOTION):
            reasons[rows[local]] = motion_reason(float(t_min[local]),
                                                 MOTION_LIMITS[int(binding[local])])
        for local in np.flatnonzero(status == _TOO_SLOW):
            reasons[rows[local]] = (f'no phase time up to {PHASE_TIME_RANGE[1]:g} s keeps a '
                                    f'margin of {margin:g}')
        index = np.flatnonzero(status == _FOUND)
        if len(index):
            chosen = rows[index]
            phase_time[chosen] = found[index]
            min_margin[chosen], adhesion[chosen], peak[chosen], which = \
                loads.evaluate(index, found[index])
            for i, w in zip(chosen, which):
                limit[i] = LIMITS[int(w)]
        # Nothing to do (the goal is the start pose): no plan, the robot rests where it is.
        idle = rows[status == _IDLE]
        peak[idle] = holding_force(robot, maneuvers.start_normal)
        phase_time[idle] = 0.0
        min_margin[idle] = adhesion[idle] = hold[idle] = \
            1.0 - peak[idle] / robot.max_magnet_force
    duration = phases * phase_time
    for i in np.flatnonzero(phases > 0):
        if not reasons[i]:
            reasons[i] = _refused(float(duration[i]), command_horizon)
    for i in np.flatnonzero([bool(r) for r in reasons]):
        phase_time[i] = duration[i] = min_margin[i] = adhesion[i] = peak[i] = np.nan
        limit[i] = ''
    return Reach(phase_time, duration, phases, min_margin, adhesion, hold, peak, limit, reasons)


_FOUND, _STATIC, _TOO_SLOW, _IDLE, _MOTION = 0, 1, 2, 3, 4
#: The motion limits, as :func:`_motion_limited` names the one that binds.
MOTION_LIMITS = ('max_roll_rate', 'max_steer_rate', 'max_acceleration')


def _motion_limited(loads: _Loads, radius: float,
                    limits: MotionLimits) -> Tuple[np.ndarray, np.ndarray]:
    """
    Closed-form T_min [s] of each maneuver and the index of its binding limit (shapes (q,)).

    Profile (9) peaks at w* = 2 theta / T with |u| = 4 theta / T^2 for a phase of angle theta
    (:func:`~rolling_disk_ros.core.feasibility.phase_time.motion_limited_phase_time`): the roll's
    angle is L / r, the turns' their steering angles.
    """
    roll = np.where(loads.rolling, loads.lengths / radius, 0.0)
    turn = np.where(loads.turning, loads.turn_angles, 0.0).max(axis=1)
    bounds = np.stack((2.0 * roll / limits.max_roll_rate, 2.0 * turn / limits.max_steer_rate,
                       2.0 * np.sqrt(np.maximum(roll, turn) / limits.max_acceleration)), axis=1)
    return bounds.max(axis=1) * (1.0 + MOTION_LIMIT_SLACK), np.argmax(bounds, axis=1)


def _search(loads: _Loads, margin: float, t0: float,
            t_min: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Vectorised :func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`.

    ``t_min`` (shape (q,)) is each maneuver's motion-limited phase time [s]. Returns the phase
    times (shape (q,)) and a status per maneuver (found, statically infeasible, too slow even
    at the longest phase time, nothing to do, beyond the motion limits at every phase time).
    """
    count = len(loads.lengths)
    shortest, longest = PHASE_TIME_RANGE
    status = np.full(count, _FOUND)
    status[loads.phases == 0] = _IDLE
    status[(status == _FOUND) & (loads.static < margin)] = _STATIC
    status[(status == _FOUND) & (t_min > longest)] = _MOTION

    def ok(index: np.ndarray, times: np.ndarray) -> np.ndarray:
        return (times >= t_min[index]) & (loads.evaluate(index, times)[0] >= margin)

    hi = np.full(count, t0)
    steps = np.zeros(count, dtype=int)
    active = np.flatnonzero(status == _FOUND)
    todo = active[~ok(active, hi[active])]
    while len(todo):
        hi[todo] *= 2.0
        steps[todo] += 1
        over = (steps[todo] > MAX_BRACKET_STEPS) | (hi[todo] > longest)
        capped = todo[over]
        hi[capped] = np.minimum(hi[capped], longest)
        status[capped[~ok(capped, hi[capped])]] = _TOO_SLOW
        rest = todo[~over]
        todo = rest[~ok(rest, hi[rest])]
    active = np.flatnonzero(status == _FOUND)
    top = hi.copy()
    lo = hi / 2.0
    todo = active[ok(active, lo[active])]
    while len(todo):
        hi[todo], lo[todo] = lo[todo], lo[todo] / 2.0
        steps[todo] += 1
        todo = todo[steps[todo] <= 2 * MAX_BRACKET_STEPS]
        todo = todo[ok(todo, lo[todo])]
    # As the scalar search: T_min (or the shortest phase time) itself if it is feasible.
    floor = np.maximum(t_min, shortest)
    short = active[lo[active] < floor[active]]
    at_floor = short[ok(short, floor[short])]
    hi[at_floor] = floor[at_floor]
    lo[short] = floor[short]
    todo = active
    for _ in range(MAX_BRACKET_STEPS):
        bisect = todo
        while True:
            bisect = bisect[hi[bisect] / lo[bisect] - 1.0 > PHASE_TIME_TOLERANCE]
            if not len(bisect):
                break
            mid = np.sqrt(lo[bisect] * hi[bisect])
            good = ok(bisect, mid)
            hi[bisect[good]] = mid[good]
            lo[bisect[~good]] = mid[~good]
        if not len(todo):
            break
        grid = np.geomspace(hi[todo], top[todo], CHECK_POINTS, axis=1)
        good = ok(np.repeat(todo, CHECK_POINTS - 1), grid[:, 1:].reshape(-1)).reshape(
            len(todo), CHECK_POINTS - 1)
        failing = ~good.all(axis=1)
        again = todo[failing]
        worst = np.where(good[failing], -np.inf, grid[failing, 1:]).max(axis=1)
        lo[again] = worst
        hi[again] = np.where(grid[failing] > worst[:, None], grid[failing],
                             np.inf).min(axis=1)
        todo = again
    return hi, status


def _refused(duration: float, command_horizon: float) -> str:
    """Return the planner's refusal of a plan lasting ``duration`` [s] (command horizon), or ''."""
    if duration > command_horizon:
        return (f'the planner refuses it: the plan lasts {duration:.6g} s, more than '
                f'command_horizon = {command_horizon:g} s')
    return ''
