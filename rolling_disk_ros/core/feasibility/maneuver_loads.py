"""
The loads of many maneuvers at once, for any phase time: the bridge's torque law where they peak.

For the maneuvers of :func:`~rolling_disk_ros.core.feasibility.maneuver_layout.plan_maneuvers`,
:class:`ManeuverLoads` evaluates the plan's loads with the bridge's torque law
(:mod:`rolling_disk_ros.core.robot.torque_law`) where they peak, instead of on an integrated
trajectory, with the time scaling of the scalar search (rates scale with 1 / T, accelerations
with 1 / T^2):

- steering in place at a point x by an angle a (w_r = 0, so a_t = 0): the magnet needs
  max(F_hold(x), 0) and the wheel holds -m r (g . gamma) as gamma sweeps the angle, both
  independent of T (the largest |g . gamma| over the sweep is found exactly, g . gamma being
  A cos theta + B sin theta); the steering torque I_s u2 + (2/3) mu F_c a_patch sgn_e(w_s) is
  monotone within each half of the bang-bang profile (9) and largest at the switch, with
  |u2| = 4 |a| / T^2 and |w_s| = 2 |a| / T;
- rolling the geodesic of length L (u2 = w_s = 0, so no steering torque): at the sampled points
  s_j of the geodesic (:data:`~rolling_disk_ros.core.feasibility.maneuver_layout.ROLL_SAMPLES`
  + 1 equal arc-length steps; on a plane, where the loads are monotone in each half of the roll,
  its ends and its switch), where the profile (9) gives the speed
  v_j = (2 L / T) sqrt(2 min(s_j, L - s_j) / L) and the tangential acceleration a = +-4 L / T^2
  (both signs at the switch s = L / 2). There a_t = a gamma with gamma tangent and unit, so the
  law's F_req, F_c and tau_roll need only the scalars g . n, g . gamma, |g_t|^2 and kappa_n of
  each point: |a_t - g_t|^2 = a^2 - 2 a (g . gamma) + |g_t|^2 (the law's ``*_projected``
  functions take them). At rest (the T -> infinity limit) the same points and the steering
  sweeps give the static margin.

On a plane the loads are monotone between those instants, so the margins are exact; on curved
surfaces they are exact to the arc-length sampling (a scalar plan sampled 200 times per phase
agrees to about 1e-4 in the margin, see test/test_reachability.py).
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from rolling_disk_ros.core.feasibility.maneuver_layout import Maneuvers
from rolling_disk_ros.core.planning.maneuver import ANGLE_TOLERANCE
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.robot.torque_law import contact_normal_force, \
    contact_normal_force_projected, holding_force, limit_margin, limit_margins, \
    required_magnet_force_projected, rolling_torque, rolling_torque_projected, steering_torque
from rolling_disk_ros.core.surfaces import Surface

#: Names of the limits, in the order of
#: :func:`~rolling_disk_ros.core.robot.torque_law.limit_margins`, as
#: :func:`~rolling_disk_ros.core.feasibility.reachability.reach` reports the one that binds.
LIMITS = ('magnet', 'wheel torque', 'steer torque')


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


class ManeuverLoads:
    """
    The load model of maneuvers ``rows``: the T-independent parts once, the rest for any T.

    Attributes
    ----------
    lengths : ndarray, shape (q,)
        Geodesic lengths L [m].
    rolling : ndarray of bool, shape (q,)
        The maneuver rolls (L > 0).
    turning : ndarray of bool, shape (q, 2)
        Phases 1 and 3 turn (by more than the planner's angle tolerance).
    turn_angles : ndarray, shape (q, 2)
        Their |angles| [rad].
    phases : ndarray of int, shape (q,)
        Number of phases.
    static : ndarray, shape (q,)
        The margin at rest anywhere along the maneuver (T -> infinity) ...
    static_at : ndarray, shape (q, 3)
        ... the point where it is smallest ...
    static_need, static_wheel : ndarray, shape (q,)
        ... and the largest magnet need [N] and wheel torque [N m] at rest.

    """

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
        r = robot.disk_radius
        t = phase_time[:, None]
        length = self.lengths[index][:, None]
        accel = self.signs * (4.0 * length / (t * t))
        speed = (2.0 * length / t) * self.speed_shape
        g_gamma = self.gravity_along[index]
        centripetal = speed * speed * self.curvatures[index]
        traction = np.sqrt(np.maximum(accel * (accel - 2.0 * g_gamma)
                                      + self.gravity_tangent2[index], 0.0))
        g_n = self.gravity_normal[index]
        need = np.maximum(required_magnet_force_projected(robot, traction, g_n, centripetal),
                          self.hold_path[index])
        contact = contact_normal_force_projected(robot, g_n, centripetal,
                                                 np.minimum(need, robot.max_magnet_force))
        wheel = np.abs(rolling_torque_projected(robot, g_gamma, accel / r, speed / r, contact))
        rolling = self.rolling[index]
        peak = np.maximum(np.where(rolling, need.max(axis=1), -np.inf), self.turn_need[index])
        wheel_peak = np.maximum(np.where(rolling, wheel.max(axis=1), -np.inf),
                                self.fixed_wheel[index])
        angles = self.turn_angles[index]
        steer = np.abs(steering_torque(robot, 4.0 * angles / (t * t), 2.0 * angles / t,
                                       self.turn_contact[index]))
        steer_peak = np.where(self.turning[index], steer, 0.0).max(axis=1)
        margins = np.stack(limit_margins(robot, peak, wheel_peak, steer_peak), axis=1)
        return margins.min(axis=1), margins[:, 0], peak, np.argmin(margins, axis=1)
