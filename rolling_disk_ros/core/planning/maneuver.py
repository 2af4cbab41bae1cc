"""
The three-phase rest-to-rest motion planner of the paper, section III.

(1) steer in place from gamma0 to the heading gamma1 of the path at x0; (2) roll along the path
to xf, arriving with heading gamma2; (3) steer in place to gammaf. Each phase uses the bang-bang
profile (9) and lasts T. The path is the shortest geodesic from x0 to xf (the straight segment
on a plane, the great circle on a sphere, as in sections IV-B and V-B), so phase 2 is pure
rolling. All angles use ``atan2`` with the signed axis; the paper's ``tan^-1(a / b)`` is wrong
past 90 degrees and divides by zero at 90 degrees.

Cases the paper leaves out are handled: a goal at the start point (steer only), 180 degree
turns, antipodal points on a sphere (the great circle along the current heading), a goal
heading that is not tangent (projected; rejected if within 1 degree of the normal), and a goal
position off the surface (projected within a tolerance, rejected beyond it). Phases that have
nothing to do are left out, so a plan has one to three phases, or none at all.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import check_position, MAX_COORDINATE
from rolling_disk_ros.core.base.profiles import bang_bang, input_at, ROLL, Segment, STEER
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.plane_section import plane_section, roll_segments, \
    ROLL_SUBSEGMENTS
from rolling_disk_ros.core.surfaces import InsideSurface, Plane, Sphere, Surface
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic

#: Default largest distance of a goal from the surface that is projected, not rejected [m].
SURFACE_TOLERANCE = 0.01
#: A heading whose tangent part is below sin(1 degree) of its length is "along the normal".
MIN_TANGENT_FRACTION = math.sin(math.radians(1.0))
#: Phases moving less than this angle [rad] are left out of the plan.
ANGLE_TOLERANCE = 1e-12
#: Path choices of :func:`plan_maneuver`.
PATHS = ('geodesic', 'plane_section')
#: Rolling directions of :func:`plan_maneuver`: the paper's (heading along the path), backwards
#: (heading against it, negative rolling rate), or whichever of the two turns less in all.
ROLL_DIRECTIONS = ('forward', 'backward', 'shorter')
#: Paths shorter than this [m] mean the goal is at the start point.
LENGTH_TOLERANCE = 1e-12
#: Range of the disk radius r [m] (real robots: 25 to 75 mm).
DISK_RADIUS_RANGE = (1e-3, 10.0)
#: Range of the phase time T [s]: below 1 ms the bang-bang accelerations 4 angle / T^2 lose
#: their meaning, beyond an hour the maneuver is not one.
PHASE_TIME_RANGE = (1e-3, 3600.0)
#: Range of the surface tolerance [m].
SURFACE_TOLERANCE_RANGE = (0.0, MAX_COORDINATE)
#: Range of the plane-section segments per half of the rolling phase.
SECTION_SEGMENTS_RANGE = (1, 100000)


def check_range(name: str, value: float, allowed: Tuple[float, float], unit: str) -> float:
    """
    Return ``value`` as a float if it is a finite number within ``allowed`` (inclusive).

    Raises
    ------
    InvalidParameterError
        Naming ``name``, the value and the range.

    """
    low, high = allowed
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and low <= number <= high):
        raise InvalidParameterError(name, value, f'a number in [{low:g}, {high:g}] {unit}')
    return number


@dataclass(frozen=True)
class Phase:
    """
    One rest-to-rest phase: kind ('steer' or 'roll'), timing and the angle it moves.

    ``angle`` is the heading change about n [rad] for 'steer' and the wheel's rolling angle
    (path length / r) [rad] for 'roll'; ``peak_rate`` = 2 angle / duration [rad/s].
    """

    kind: str
    start: float
    duration: float
    angle: float
    peak_rate: float


@dataclass(frozen=True, eq=False)
class Plan:
    """
    A planned maneuver: constant-acceleration segments and what they should achieve.

    Attributes
    ----------
    segments : tuple of Segment
        The input profile, contiguous from time 0.
    phases : tuple of Phase
        The phases the segments implement.
    start : DiskState
        The start state (at rest) the plan was made from.
    goal_position, goal_heading : ndarray, shape (3,)
        The goal after projection onto the surface and its tangent plane.
    path : Geodesic
        The contact path of the rolling phase.

    """

    segments: Tuple[Segment, ...]
    phases: Tuple[Phase, ...]
    start: DiskState
    goal_position: np.ndarray
    goal_heading: np.ndarray
    path: Geodesic

    @property
    def duration(self) -> float:
        """Total length of the plan [s]."""
        return self.segments[-1].end if self.segments else 0.0

    def input_at(self, t: float) -> Tuple[float, float]:
        """(u1, u2) at time ``t`` [s] since the plan's start."""
        return input_at(self.segments, t)


def steering_angle(gamma_from: np.ndarray, gamma_to: np.ndarray, n: np.ndarray) -> float:
    """
    Signed angle [rad] in (-pi, pi] turning ``gamma_from`` into ``gamma_to`` about ``n``.

    atan2(n . (gamma_from x gamma_to), gamma_from . gamma_to); both tangent at the same point.
    """
    return math.atan2(float(n @ np.cross(gamma_from, gamma_to)), float(gamma_from @ gamma_to))


def _roll_turns(normals: Tuple[np.ndarray, np.ndarray], radius: float, gamma0: np.ndarray,
                gammaf: np.ndarray, path: Geodesic,
                sense: float) -> Tuple[Tuple[str, float], ...]:
    """
    Return the three phases' (kind, angle) along ``path``, forwards (sense 1) or backwards (-1).

    Backwards the heading is -tangent along the whole path and the rolling angle -L / r: the
    contact point moves by r w_r gamma, the same velocity as forwards.
    """
    return ((STEER, steering_angle(gamma0, sense * path.start_tangent, normals[0])),
            (ROLL, sense * path.length / radius),
            (STEER, steering_angle(sense * path.end_tangent, gammaf, normals[1])))


def _finite_vector(name: str, value: np.ndarray) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f'{name} must be three finite numbers, got {value!r}') from None
    if v.shape != (3,) or not all(map(math.isfinite, v.tolist())):
        raise PlanningError(f'{name} must be three finite numbers, got '
                            f'{np.asarray(value).tolist()}')
    return v


def project_pose(surface: Surface, position: np.ndarray, heading: np.ndarray, what: str = 'goal',
                 surface_tolerance: float = SURFACE_TOLERANCE) -> Tuple[np.ndarray, np.ndarray]:
    """
    Project a pose onto the surface and its tangent plane, or reject it.

    Parameters
    ----------
    surface : Surface
        The surface M.
    position, heading : array_like, shape (3,)
        The pose; the heading need not be unit or exactly tangent.
    what : str
        'goal' or 'start', for the error messages.
    surface_tolerance : float
        Largest distance from M that is projected [m].

    Returns
    -------
    (x, gamma) : ndarray, shape (3,) each
        The point on M and the unit tangent heading.

    Raises
    ------
    PlanningError
        Non-finite numbers, a coordinate beyond :data:`~rolling_disk_ros.core.base.limits.
        MAX_COORDINATE` (before or after projection), a position farther than
        ``surface_tolerance`` from M, or a heading within 1 degree of the normal.

    """
    p = check_position(f'{what} position', _finite_vector(f'{what} position', position))
    h = _finite_vector(f'{what} heading', heading)
    x = check_position(f'projected {what} position', surface.project(p))
    # In plain floats: this runs on every odometry message of the bridge and the planner.
    (p0, p1, p2), (x0, x1, x2) = p.tolist(), x.tolist()
    off = math.sqrt((x0 - p0) ** 2 + (x1 - p1) ** 2 + (x2 - p2) ** 2)
    if off > surface_tolerance:
        raise PlanningError(f'{what} position {p.tolist()} is {off:.6g} m off the '
                            f'{surface.kind} (tolerance {surface_tolerance:g} m)')
    n = surface.normal(x)
    (n0, n1, n2), (h0, h1, h2) = n.tolist(), h.tolist()
    length = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    along = h0 * n0 + h1 * n1 + h2 * n2
    t0, t1, t2 = h0 - along * n0, h1 - along * n1, h2 - along * n2
    tangent_length = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if not length > 0.0 or tangent_length < MIN_TANGENT_FRACTION * length:
        raise PlanningError(f'{what} heading {h.tolist()} is along the surface normal '
                            f'{np.round(n, 6).tolist()}; it must have a tangent part')
    return x, np.array((t0 / tangent_length, t1 / tangent_length, t2 / tangent_length))


def plan_maneuver(surface: Surface, radius: float, start_position: np.ndarray,
                  start_heading: np.ndarray, goal_position: np.ndarray, goal_heading: np.ndarray,
                  phase_time: float = 2.0,
                  surface_tolerance: float = SURFACE_TOLERANCE, path: str = 'geodesic',
                  section_segments: int = ROLL_SUBSEGMENTS, direction: str = 'forward') -> Plan:
    """
    Plan the rest-to-rest maneuver from a start pose to a goal pose (section III).

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m], in :data:`DISK_RADIUS_RANGE`.
    start_position, start_heading : array_like, shape (3,)
        Start pose (the disk is at rest there).
    goal_position, goal_heading : array_like, shape (3,)
        Goal pose; projected onto M within ``surface_tolerance``.
    phase_time : float
        Length T of each phase [s], in :data:`PHASE_TIME_RANGE`.
    surface_tolerance : float
        See :func:`project_pose`; in :data:`SURFACE_TOLERANCE_RANGE`.
    path : str
        'geodesic' (default): the shortest geodesic, rolled without steering. 'plane_section':
        the paper's section of M by the plane through x0 and xf containing n(x0), followed
        with steering w_s = kappa_g v during the roll, approximated by short segments
        (:mod:`rolling_disk_ros.core.planning.plane_section`); on a plane or a sphere it is the
        geodesic.
    section_segments : int
        With 'plane_section', the segments per half of the rolling phase, in
        :data:`SECTION_SEGMENTS_RANGE`; the end error falls as the square of their length
        (cylinder example: 7e-7 m with 2000, 7e-5 m with 200).
    direction : str
        One of :data:`ROLL_DIRECTIONS`. 'forward' (default): the paper's, phase 1 turns the
        heading onto the path's tangent. 'backward': onto its opposite, and phase 2 rolls the
        same path with the heading flipped and a negative rolling angle -L / r (a geodesic
        needs no steering either way). 'shorter': the one of the two whose turns |phase 1| +
        |phase 3| add up to less (forward on a tie), so a goal just behind the disk is reached
        by rolling back instead of turning about. With 'plane_section' on a surface other than
        a plane or a sphere the roll steers along the section: 'shorter' goes forward there,
        'backward' is refused.
    PlanningError
        An invalid start or goal pose (see :func:`project_pose`).

    """
    radius = check_range('disk_radius', radius, DISK_RADIUS_RANGE, 'm')
    phase_time = check_range('phase_time', phase_time, PHASE_TIME_RANGE, 's')
    surface_tolerance = check_range('surface_tolerance', surface_tolerance,
                                    SURFACE_TOLERANCE_RANGE, 'm')
    if path not in PATHS:
        raise InvalidParameterError('path', path, ' | '.join(PATHS))
    if direction not in ROLL_DIRECTIONS:
        raise InvalidParameterError('direction', direction, ' | '.join(ROLL_DIRECTIONS))
    low, high = SECTION_SEGMENTS_RANGE
    if isinstance(section_segments, bool) or not isinstance(section_segments, (int, np.integer)) \
            or not low <= section_segments <= high:
        raise InvalidParameterError('section_segments', section_segments,
                                    f'an integer in [{low}, {high}]')
    x0, gamma0 = project_pose(surface, start_position, start_heading, 'start', surface_tolerance)
    xf, gammaf = project_pose(surface, goal_position, goal_heading, 'goal', surface_tolerance)
    section = None
    # The point set (and so the section) does not depend on the side of M.
    geometry = surface.outside if isinstance(surface, InsideSurface) else surface
    if (path == 'plane_section' and not isinstance(geometry, (Plane, Sphere))
            and float(np.linalg.norm(xf - x0)) > LENGTH_TOLERANCE):
        curve, *section = plane_section(surface, x0, xf)
    else:
        curve = shortest_geodesic(surface, x0, xf, gamma0)
    path = curve
    if path.length <= LENGTH_TOLERANCE:
        turns = ((STEER, steering_angle(gamma0, gammaf, surface.normal(x0))),)
    else:
        if section is not None and direction == 'backward':
            raise InvalidParameterError('direction', direction,
                                        "'forward' | 'shorter' with a plane section")
        normals = (surface.normal(x0), surface.normal(xf))
        options = [_roll_turns(normals, radius, gamma0, gammaf, path, sense)
                   for sense in ((1.0,) if direction == 'forward' or section is not None
                                 else (-1.0,) if direction == 'backward' else (1.0, -1.0))]
        turns = min(options, key=lambda phases: abs(phases[0][1]) + abs(phases[2][1]))
    segments = []
    phases = []
    t = 0.0
    for kind, angle in turns:
        if abs(angle) <= ANGLE_TOLERANCE:
            continue
        if kind == ROLL and section is not None:
            segments.extend(roll_segments(t, phase_time, radius, path.length, *section,
                                          subsegments=section_segments))
        else:
            segments.extend(bang_bang(t, phase_time, angle, kind))
        phases.append(Phase(kind, t, phase_time, angle, 2.0 * angle / phase_time))
        t += phase_time
    return Plan(tuple(segments), tuple(phases), DiskState(x0, gamma0), xf, gammaf, path)
