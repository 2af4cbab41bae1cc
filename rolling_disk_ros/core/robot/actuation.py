"""
The command bridge's output for one state: the torque law in plain floats, scaled and clamped.

:func:`actuate` applies the torque law (:mod:`rolling_disk_ros.core.robot.torque_law`, whose
module docstring has the model) to one state and command, written out on the components (the
bridge runs it at every output, where numpy's per-call cost on 3-vectors would dominate; it is
tested against the law's array functions). On top of the law it decides what is sent: when
F_req exceeds F_max both commanded accelerations are scaled by the largest s in [0, 1] for which
the requirement meets F_max (this keeps the ratio u2 / u1 and so the path's geodesic curvature),
then each torque is clamped to its limit. :func:`actuate_ahead` raises the magnet to cover the
commands due soon and evaluates the law for the state the command leads to over the output
period; :func:`brake_and_hold`, :func:`hold` and :func:`hold_without_state` are the safe outputs
with nothing to carry out (idle, e-stop, no state).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.model.braking import braking_time
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.robot.smooth_sign import held_sign
from rolling_disk_ros.core.robot.torque_law import worst_case_holding_force
from rolling_disk_ros.core.surfaces import Surface


@dataclass(frozen=True, eq=False)
class Actuation:
    """
    What the model asks for one state and command, and what the bridge sends.

    Attributes
    ----------
    required_magnet_force : float
        F_req [N] for the command as given (negative when gravity alone presses hard enough).
    holding_force : float
        F_hold [N]: what holds the robot at rest at this orientation, with SF.
    magnet_need : float
        The full need [N]: max(F_req, F_hold, 0) and the F_req of every upcoming command
        (:func:`actuate_ahead`), not capped; above ``max_magnet_force`` the robot cannot be
        held through what is commanded (infeasible), even if the command in force can.
    magnet_force : float
        The setpoint [N]: max(F_req, F_hold, 0) (and the setpoints of any upcoming commands,
        :func:`actuate_ahead`) capped at ``max_magnet_force``.
    magnet_current : float
        Coil current for ``magnet_force`` [A].
    contact_force : float
        F_c [N] with the setpoint and the accelerations actually sent.
    traction_force : float
        |f| = m |a_t - g_t| [N] for the accelerations actually sent.
    wheel_torque_demand, steer_torque_demand : float
        The torques the command as given needs [N m].
    acceleration_scale : float
        s in [0, 1] applied to (u1, u2) because the magnet cannot hold the full command.
    wheel_torque, steer_torque : float
        The torques sent [N m]: scaled, then clamped to their limits.
    margin : float
        Smallest unused fraction of the magnet and torque limits for the command as given;
        negative when infeasible.
    adhesion_limited : bool
        F_req > ``max_magnet_force``: the accelerations were scaled down.
    torque_saturated : bool
        A torque was clamped to its limit.

    """

    required_magnet_force: float
    holding_force: float
    magnet_need: float
    magnet_force: float
    magnet_current: float
    contact_force: float
    traction_force: float
    wheel_torque_demand: float
    steer_torque_demand: float
    acceleration_scale: float
    wheel_torque: float
    steer_torque: float
    margin: float
    adhesion_limited: bool
    torque_saturated: bool

    @property
    def feasible(self) -> bool:
        """Whether the command can be carried out within every limit (margin >= 0)."""
        return self.margin >= 0.0


@dataclass(frozen=True)
class _Contact:
    """
    Geometry and motion at the contact point, as plain floats (the scalar law's input).

    n, gamma and sigma = n x gamma are 3-tuples; kappa_n, v = r w_r and v w_s (the turning
    acceleration's size along sigma) are floats.
    """

    normal: Tuple[float, float, float]
    heading: Tuple[float, float, float]
    sigma: Tuple[float, float, float]
    normal_curvature: float
    speed: float
    turn_rate: float


def _contact(surface: Surface, robot: RobotParameters, position: np.ndarray,
             heading: np.ndarray, rolling_rate: float, steering_rate: float) -> _Contact:
    n, shape = surface.normal_and_shape_operator(np.asarray(position, dtype=float))
    n0, n1, n2 = n.tolist()
    h0, h1, h2 = np.asarray(heading, dtype=float).tolist()
    (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = shape.tolist()
    kappa = (h0 * (s00 * h0 + s01 * h1 + s02 * h2) + h1 * (s10 * h0 + s11 * h1 + s12 * h2)
             + h2 * (s20 * h0 + s21 * h1 + s22 * h2))
    speed = robot.disk_radius * float(rolling_rate)
    return _Contact((n0, n1, n2), (h0, h1, h2),
                    (n1 * h2 - n2 * h1, n2 * h0 - n0 * h2, n0 * h1 - n1 * h0), kappa, speed,
                    speed * float(steering_rate))


def _adhesion_scale(robot: RobotParameters, contact: _Contact, u1: float, g_n: float,
                    g_t: Tuple[float, float, float]) -> float:
    """
    Largest s in [0, 1] with F_req(s u1) <= F_max; the best s if even s = 0 is too much.

    F_req(s) <= F_max  <=>  |s A + B| <= R with A = r u1 gamma, B = v w_s sigma - g_t and
    R = mu (F_max / (SF m) - g . n - v^2 kappa_n): a quadratic in s.
    """
    ru1 = robot.disk_radius * u1
    a0, a1, a2 = (ru1 * h for h in contact.heading)
    turn = contact.turn_rate
    b0, b1, b2 = (turn * s - g for s, g in zip(contact.sigma, g_t))
    reach = robot.friction_coefficient * (
        robot.max_magnet_force / (robot.safety_factor * robot.mass) - g_n
        - contact.speed ** 2 * contact.normal_curvature)
    aa = a0 * a0 + a1 * a1 + a2 * a2
    ab = a0 * b0 + a1 * b1 + a2 * b2
    bb = b0 * b0 + b1 * b1 + b2 * b2
    if aa == 0.0:
        return 0.0
    if reach < 0.0 or bb - ab * ab / aa > reach * reach:
        # Even the best s leaves the requirement above F_max: take the s closest to it.
        return min(1.0, max(0.0, -ab / aa))
    root = math.sqrt(ab * ab - aa * (bb - reach * reach))
    return min(1.0, max(0.0, (-ab + root) / aa))


def actuate(robot: RobotParameters, surface: Surface, state: DiskState, u1: float,
            u2: float, extra_traction: float = 0.0) -> Actuation:
    """
    Torques, magnet setpoint, feasibility and margin for command (u1, u2) in ``state``.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    surface : Surface
        The surface M (its normal and shape operator at the contact point are used).
    state : DiskState
        Contact point, heading and rates (w_r, w_s) [rad/s].
    u1, u2 : float
        Commanded rolling and steering accelerations [rad/s^2].
    extra_traction : float
        Tangential force [N] >= 0 the contact carries beyond the model's (learnt by
        :class:`~rolling_disk_ros.core.control.wheel_integral.WheelIntegral`): the magnet need
        grows by SF ``extra_traction`` / mu (0: the law as it is).

    Returns
    -------
    Actuation
        Demand, the outputs sent and the flags (the model:
        :mod:`~rolling_disk_ros.core.robot.torque_law`).

    """
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    return _actuate(robot, contact, state.rolling_rate, state.steering_rate, u1, u2,
                    extra_traction=extra_traction)


def _actuate(robot: RobotParameters, contact: _Contact, rolling_rate: float,
             steering_rate: float, u1: float, u2: float,
             magnet_floor: float = 0.0, window: float = 0.0,
             headings: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None,
             extra_traction: float = 0.0) -> Actuation:
    """
    Apply the torque law to one state, in plain floats; then scale and clamp (module docstring).

    The same formulas as the law's array functions
    (:mod:`~rolling_disk_ros.core.robot.torque_law`: ``required_magnet_force``,
    ``holding_force``, ``contact_normal_force``, ``rolling_torque``, ``steering_torque``,
    ``limit_margin``), written out on the components: the bridge runs this at every output,
    where numpy's per-call cost on 3-vectors would dominate. With a ``window`` > 0
    (:func:`actuate_ahead`) the resistances are
    :func:`~rolling_disk_ros.core.robot.smooth_sign.held_sign`'s and the gravity torque is the
    mean over ``headings`` (the start, middle and end of the hold), as the law's torques are
    when held over a period. ``extra_traction``: as for :func:`actuate`.
    """
    m, r, mu = robot.mass, robot.disk_radius, robot.friction_coefficient
    f_max = robot.max_magnet_force
    sf_m = robot.safety_factor * m
    g0, g1, g2 = robot.gravity_components
    n0, n1, n2 = contact.normal
    h0, h1, h2 = contact.heading
    s0, s1, s2 = contact.sigma
    v, kappa, turn = contact.speed, contact.normal_curvature, contact.turn_rate
    centripetal = v * v * kappa
    g_n = g0 * n0 + g1 * n1 + g2 * n2
    gt0, gt1, gt2 = g0 - g_n * n0, g1 - g_n * n1, g2 - g_n * n2
    # a_t - g_t with a_t = r u1 gamma + v w_s sigma.
    ru1 = r * u1
    d0 = ru1 * h0 + turn * s0 - gt0
    d1 = ru1 * h1 + turn * s1 - gt1
    d2 = ru1 * h2 + turn * s2 - gt2
    traction = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    required = sf_m * (traction / mu + g_n + centripetal)
    hold_force = max(0.0, sf_m * (math.sqrt(gt0 * gt0 + gt1 * gt1 + gt2 * gt2) / mu + g_n))
    need = max(required, hold_force, magnet_floor, 0.0) \
        + robot.safety_factor * extra_traction / mu
    magnet = min(need, f_max)
    contact_force = magnet - m * (g_n + centripetal)
    pressed = max(contact_force, 0.0)
    wheel_slope = robot.rolling_inertia
    # The share c of each resistance the law compensates (and believes in, for held_sign).
    share = robot.friction_compensation
    rolling_arm = share * robot.rolling_resistance_arm * pressed
    scrub_torque = share * (2.0 / 3.0) * mu * pressed * robot.contact_patch_radius

    smoothing = robot.friction_smoothing_rate
    gravity_torque = m * r * (g0 * h0 + g1 * h1 + g2 * h2)
    slope = 0.0
    if headings is not None:
        # The gravity torque's mean over the hold (Simpson) and its rate of change.
        (f0, f1, f2), (c0, c1, c2), (l0, l1, l2) = (h.tolist() for h in headings)
        gravity_torque = m * r * (g0 * (f0 + 4.0 * c0 + l0) + g1 * (f1 + 4.0 * c1 + l1)
                                  + g2 * (f2 + 4.0 * c2 + l2)) / 6.0
        slope = -m * r * (g0 * (l0 - f0) + g1 * (l1 - f1) + g2 * (l2 - f2)) / (2.0 * window)

    def resistances(a1: float, a2: float) -> Tuple[float, float]:
        """Return the rolling resistance and pivot scrub [N m] under (a1, a2) held over window."""
        if window <= 0.0:
            return (rolling_arm * math.tanh(rolling_rate / smoothing),
                    scrub_torque * math.tanh(steering_rate / smoothing))
        return (rolling_arm * held_sign(wheel_slope, rolling_arm, rolling_rate, a1, window,
                                        smoothing, slope),
                scrub_torque * held_sign(robot.steer_inertia, scrub_torque, steering_rate, a2,
                                         window, smoothing))

    rolling_resistance, scrub = resistances(u1, u2)
    wheel_demand = wheel_slope * u1 - gravity_torque + rolling_resistance
    steer_demand = robot.steer_inertia * u2 + scrub
    margin = min(1.0 - need / f_max, 1.0 - abs(wheel_demand) / robot.max_wheel_torque,
                 1.0 - abs(steer_demand) / robot.max_steer_torque)
    limited = required > f_max
    if limited:
        scale = _adhesion_scale(robot, contact, u1, g_n, (gt0, gt1, gt2))
        ru1 = r * scale * u1
        d0 = ru1 * h0 + turn * s0 - gt0
        d1 = ru1 * h1 + turn * s1 - gt1
        d2 = ru1 * h2 + turn * s2 - gt2
        traction = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if window > 0.0:
            rolling_resistance, scrub = resistances(scale * u1, scale * u2)
        wheel = wheel_slope * (scale * u1) - gravity_torque + rolling_resistance
        steer = robot.steer_inertia * (scale * u2) + scrub
    else:
        scale = 1.0
        wheel, steer = wheel_demand, steer_demand
    wheel_sent = min(max(wheel, -robot.max_wheel_torque), robot.max_wheel_torque)
    steer_sent = min(max(steer, -robot.max_steer_torque), robot.max_steer_torque)
    return Actuation(
        required_magnet_force=required, holding_force=hold_force, magnet_need=need,
        magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=contact_force,
        traction_force=m * traction,
        wheel_torque_demand=wheel_demand, steer_torque_demand=steer_demand,
        acceleration_scale=scale, wheel_torque=wheel_sent, steer_torque=steer_sent,
        margin=margin, adhesion_limited=limited,
        torque_saturated=wheel_sent != wheel or steer_sent != steer)


def actuate_ahead(robot: RobotParameters, surface: Surface, state: DiskState,
                  command: Tuple[float, float],
                  upcoming: Sequence[Tuple[float, float]] = (),
                  lead: float = 0.0, window: Optional[float] = None,
                  extra_traction: float = 0.0) -> Actuation:
    """
    Compute the actuation for ``command``, the magnet raised to cover ``upcoming`` ones too.

    The magnet cannot follow a step in the requirement at once (coil L/R time constant), and
    the state a setpoint is computed from is already a little old. So the command bridge sets
    the magnet to the largest setpoint of every command in force between the state's stamp
    and a short lookahead; the torques are those of ``command`` alone. ``magnet_need`` and
    ``margin`` count the upcoming requirements uncapped, so a command in force that the magnet
    can hold does not hide an upcoming one (or a stop) that it cannot.

    Torques held over an output period T drift from what the moving robot needs (the gravity
    torque follows the heading, the resistances' smooth sign the rates: from rest the held
    torque carries no pivot scrub at all). With ``lead`` = T / 2 everything is computed for the
    state ``command`` leads to after ``lead`` seconds (the kinematic model (4)-(7)), so that
    the held torque is the mean need over the period to second order in T. Over the hold
    [lead - window, lead + window] the gravity torque is averaged by Simpson's rule and each
    resistance is compensated with :func:`~rolling_disk_ros.core.robot.smooth_sign.held_sign`,
    so that the period ends at the commanded rates despite the stiffness the resistances give
    them (docs/dynamics.md).

    Parameters
    ----------
    robot, surface, state
        As for :func:`actuate`.
    command : (float, float)
        (u1, u2) in force now [rad/s^2].
    upcoming : sequence of (float, float)
        Other commands whose requirement the magnet must already cover.
    lead : float
        Compute for the state this far ahead [s], >= 0 (0: the state as given).
    window : float, optional
        Half the time the torques are held about that state [s], at most ``lead`` (default
        ``lead``: the hold period [0, 2 lead]; 0: the law at that state alone). A bridge whose
        state is older than its output instant leads by that age plus half its period, with a
        window of half its period.
    extra_traction : float
        As for :func:`actuate` [N].

    """
    window = lead if window is None else min(window, lead)
    headings = None
    if lead > 0.0:
        u1, u2 = command
        if window > 0.0:
            # Simpson's rule for the mean of g . gamma over the hold [lead - window, lead +
            # window]: its error is O(window^4), where the mid-period heading's O(window^2)
            # has one sign all through a turn and adds up in w_r.
            first = integrate_segment(surface, robot.disk_radius, state, u1, u2,
                                      lead - window) if lead > window else state
            state = integrate_segment(surface, robot.disk_radius, first, u1, u2, window)
            last = integrate_segment(surface, robot.disk_radius, state, u1, u2, window)
            headings = (first.heading, state.heading, last.heading)
        else:
            state = integrate_segment(surface, robot.disk_radius, state, u1, u2, lead)
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    rates = (state.rolling_rate, state.steering_rate)
    others = {tuple(u) for u in upcoming} - {tuple(command)}
    floor = max((_actuate(robot, contact, *rates, *u).magnet_need for u in others),
                default=0.0)
    return _actuate(robot, contact, *rates, *command, floor, window, headings, extra_traction)


def brake_and_hold(robot: RobotParameters, surface: Surface, state: DiskState, period: float,
                   deceleration: float, extra_traction: float = 0.0) -> Actuation:
    """
    Safe output with nothing commanded (idle, watchdog, inactive): brake to rest, then hold.

    The commanded accelerations are u = -(w_r, w_s) / max(D, ``period``), with D the shortest
    time that brings both rates to zero together within ``deceleration``
    (:func:`~rolling_disk_ros.core.model.braking.braking_time`): both rates fall uniformly (the
    disk stops on the curve it was on), and once a rate is within ``deceleration`` x ``period`` of
    zero the next output period ends at rest. That last period leaves the resistances
    uncompensated (the law at rates zero): they only help to stop the disk, and static friction
    holds it, whatever the real contact force. Compensating them with the smooth sign of a rate
    within a few w_e of zero would turn a believed contact force above the real one (a weaker
    magnet) into a negative damping (1 - F_real / F_believed) R / (I w_e) that spins the disk up
    at rest. At rest u = 0, and the torques are the law's for it:
    tau_roll = -m r (g . gamma) (the wheel holds the robot against gravity along its heading:
    m r |g| heading up a wall), tau_steer = 0, clamped to the limits; the magnet setpoint is the
    law's (at least the holding force). On a floor at rest both torques are zero.

    Parameters
    ----------
    robot, surface, state
        As for :func:`actuate`.
    period : float
        The output period [s], > 0: the shortest braking.
    deceleration : float
        Bound on |u1| and |u2| while braking [rad/s^2], > 0.
    extra_traction : float
        As for :func:`actuate` [N].

    """
    duration = max(braking_time(state.rolling_rate, state.steering_rate, deceleration,
                                deceleration), period)
    u1, u2 = -state.rolling_rate / duration, -state.steering_rate / duration
    if duration == period:
        state = replace(state, rolling_rate=0.0, steering_rate=0.0)
    return actuate(robot, surface, state, u1, u2, extra_traction)


def hold(robot: RobotParameters, surface: Surface, state: DiskState) -> Actuation:
    """
    Safe output for an e-stop or a shutdown: zero torques, magnet never below holding.

    The setpoint is the one for zero accelerations in the current state, which is at least the
    holding force at rest for the current orientation (and covers the centripetal load of a
    robot still moving).
    """
    return replace(actuate(robot, surface, state, 0.0, 0.0), wheel_torque=0.0,
                   steer_torque=0.0, torque_saturated=False)


def hold_without_state(robot: RobotParameters) -> Actuation:
    """
    Safe output when the state is unknown: zero torques, worst-case holding force.

    The setpoint is :func:`~rolling_disk_ros.core.robot.torque_law.worst_case_holding_force`,
    capped at ``max_magnet_force`` (flagged ``adhesion_limited`` and with a negative margin when
    the magnet cannot cover it). The contact and traction forces are unknown and reported as
    0.0.
    """
    need = worst_case_holding_force(robot)
    magnet = min(need, robot.max_magnet_force)
    return Actuation(
        required_magnet_force=need, holding_force=need, magnet_need=need, magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=0.0, traction_force=0.0,
        wheel_torque_demand=0.0, steer_torque_demand=0.0,
        acceleration_scale=0.0, wheel_torque=0.0, steer_torque=0.0,
        margin=1.0 - need / robot.max_magnet_force,
        adhesion_limited=need > robot.max_magnet_force, torque_saturated=False)
