"""
Integration of (4)-(7) that stays on the invariant set and respects input switches.

Inside a segment with constant (u1, u2) the rates are exact polynomials,
w_r(t) = w_r0 + u1 t and w_s(t) = w_s0 + u2 t, so only (x, gamma) needs a numerical method:
an explicit Runge-Kutta method (the 8th-order Dormand-Prince tableau, or one classical RK4
step for the simulator's short ticks) with steps bounded by a rotation angle of the body frame,
each step followed by the orthogonal projection onto {phi = 0, |gamma| = 1, gamma . n = 0}
(Hairer, BIT 41, 2001:
projection keeps the order of the base method). A segment is always integrated up to its end
and never across it (RK4 falls to first order when a step crosses a switch: millimetres of
error on the paper's maneuvers).

Three motions have closed forms on every surface or on surfaces that offer them, and are used
when ``closed_forms`` is on: turning in place (w_r = 0: gamma rotates about n by the exact
steering angle), rolling without steering (w_s = 0: the contact point follows a geodesic,
its geodesic curvature w_s / (r w_r) being zero; given exactly by
:meth:`Surface.geodesic_flow` where it exists) and, on the plane and the sphere, any motion
(:mod:`rolling_disk_ros.core.model.umbilic`: a rotation summed to round-off whatever the step).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import functools
import math
from typing import Iterable, List, Optional, Tuple

import numpy as np
from rolling_disk_ros.core.base.errors import IntegrationError
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.model.dynamics import (cross3, DiskState, max_invariant_residual,
                                                  project_state)
from rolling_disk_ros.core.model.umbilic import umbilic_segment
from rolling_disk_ros.core.surfaces import Surface

#: Segments at most this long [s] whose body frame turns by less than SINGLE_STEP_ANGLE [rad]
#: take one classical RK4 step (the simulator's 1 ms ticks); its error is below 1e-13.
SINGLE_STEP_TIME = 2e-3
SINGLE_STEP_ANGLE = 1e-2
#: Longer segments take adaptive steps of the 8th-order Dormand-Prince pair, accepted when the
#: embedded error estimate of x and gamma is below this (absolute, m and unit vectors); the
#: global error of the paper's maneuvers is then below 1e-12 m.
STEP_TOLERANCE = 1e-12
#: The first step of a segment turns the body frame by at most this [rad] (from the bound
#: |w_s| + |v| |N(x)|_F on its rotation rate); the error estimate sizes the later ones.
STEP_ANGLE = 0.2
#: Largest step [s], whatever the rates.
MAX_STEP = 0.25
#: Smallest step [s]: a segment that would need shorter steps (absurd rates or inputs) ends in
#: an IntegrationError instead of a crawl ...
MIN_STEP = 1e-9
#: ... and so does one needing more than this many steps (accepted or rejected), or whose body
#: frame would turn by more than MAX_STEPS * STEP_ANGLE [rad].
MAX_STEPS = 100000
#: Newton steps of the projection onto M longer than this [m] are followed by another one (a
#: step of d leaves about |N| d^2, so one step ends below 1e-16 m after a step of 1e-8 m) ...
PROJECTION_RESTEP = 1e-8
#: ... at most this many times.
PROJECTION_ITERATIONS = 8

_RK4 = (np.array([[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0]]),
        np.array([1.0, 2.0, 2.0, 1.0]) / 6.0, np.array([0.0, 0.5, 0.5, 1.0]))


@functools.lru_cache(maxsize=None)
def _dop853() -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (A, b, c, e5, e3) of Dormand and Prince's 8(5,3) pair, from SciPy.

    Imported on first use: scipy.integrate takes about a second to import, and the closed
    forms and the single RK4 steps of the simulator's ticks never need it.
    """
    from scipy.integrate import DOP853
    n = DOP853.n_stages
    return DOP853.A[:n, :n], DOP853.B, DOP853.C[:n], DOP853.E5, DOP853.E3


def load_general_integrator() -> None:
    """
    Import the general integrator's tableau now (the import costs about a second).

    A control loop calls it before it starts: its first prediction without a closed form (on
    the plane, rolling while the rates change) must not stall one of its ticks for a second.
    """
    _dop853()


@dataclass(frozen=True, eq=False)
class Trajectory:
    """
    Sampled result of :func:`simulate`.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Sample times [s].
    positions, headings : ndarray, shape (k, 3)
        x and gamma at the samples.
    rates : ndarray, shape (k, 2)
        (w_r, w_s) at the samples [rad/s].
    inputs : ndarray, shape (k, 2)
        (u1, u2) applied from each sample on [rad/s^2].
    max_residual : float
        Largest invariant residual at the samples (every segment end included; distance in m).
    final : DiskState
        The state at the last sample.

    """

    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    rates: np.ndarray
    inputs: np.ndarray
    max_residual: float
    final: DiskState


def _rotate_about(gamma: np.ndarray, n: np.ndarray, angle: float) -> np.ndarray:
    """Rotate the tangent ``gamma`` about the unit normal ``n`` by ``angle`` [rad]."""
    return math.cos(angle) * gamma + math.sin(angle) * cross3(n, gamma)


def _project(surface: Surface, y: np.ndarray) -> np.ndarray:
    """
    Orthogonal projection of y = (x, gamma) onto the invariant set, shape (6,).

    Newton steps along grad phi (one in the usual case, see PROJECTION_RESTEP), then gamma
    onto the tangent plane at the projected point, unit length; in floats (the gradients from
    :meth:`Surface.gradient_and_quadratic`). IntegrationError if the result is not finite.
    """
    x0, x1, x2, c0, c1, c2 = y.tolist()
    terms = surface.gradient_and_quadratic
    still = (0.0, 0.0, 0.0)
    for _ in range(PROJECTION_ITERATIONS):
        g0, g1, g2, _ = terms((x0, x1, x2), still)
        gg = g0 * g0 + g1 * g1 + g2 * g2
        step = float(surface.phi(np.array((x0, x1, x2)))) / gg
        x0, x1, x2 = x0 - step * g0, x1 - step * g1, x2 - step * g2
        if not abs(step) * math.sqrt(gg) > PROJECTION_RESTEP:
            break
    g0, g1, g2, _ = terms((x0, x1, x2), still)
    along = (c0 * g0 + c1 * g1 + c2 * g2) / (g0 * g0 + g1 * g1 + g2 * g2)
    c0, c1, c2 = c0 - along * g0, c1 - along * g1, c2 - along * g2
    norm = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    out = np.array((x0, x1, x2, c0 / norm, c1 / norm, c2 / norm))
    if not all(map(math.isfinite, out.tolist())):
        raise IntegrationError(f'the state left the {surface.kind} (non-finite numbers) while '
                               'integrating: the rates or inputs are out of range')
    return out


def _explicit_rk_steps(surface: Surface, radius: float, x: np.ndarray, gamma: np.ndarray,
                       w_r0: float, w_s0: float, u1: float, u2: float,
                       duration: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Projected explicit Runge-Kutta on y = (x, gamma) over one constant-input segment.

    A short segment (a simulator tick) takes one classical RK4 step. A longer one takes
    adaptive steps of the Dormand-Prince 8(5,3) pair: a step is accepted when its embedded
    error estimate is below STEP_TOLERANCE; the first one turns the body frame by at most
    STEP_ANGLE (from the bound |w_s| + |v| |N(x)|_F on its rotation rate). Every accepted
    step is followed by the projection onto the invariant set, and the last stage is then
    evaluated at the projected point, where it serves as the error estimate's stage and as the
    first stage of the next step (first same as last).

    The right-hand side is (5) with gamma^T N gamma = gamma^T H gamma / |grad phi| (equal on the
    invariant set, where gamma . n = 0, so the exact flow is the same): one gradient and one
    :meth:`Surface.gradient_and_quadratic` (floats) per stage. When the disk does not roll over the
    segment (w_r0 = u1 = 0), x stays where it is and n(x) is evaluated once.

    Raises IntegrationError if the steps would fall below MIN_STEP or exceed MAX_STEPS.
    """
    w_s_peak = max(abs(w_s0), abs(w_s0 + u2 * duration))
    v_peak = radius * max(abs(w_r0), abs(w_r0 + u1 * duration))
    rolls = not (w_r0 == 0.0 and u1 == 0.0)
    fixed_normal = None if rolls else tuple(surface.normal(x).tolist())

    terms = surface.gradient_and_quadratic

    def rhs(y: np.ndarray, tau: float) -> np.ndarray:
        x0, x1, x2, c0, c1, c2 = y.tolist()
        w_s = w_s0 + u2 * tau
        if fixed_normal is not None:
            n0, n1, n2 = fixed_normal
            return np.array((0.0, 0.0, 0.0, w_s * (n1 * c2 - n2 * c1), w_s * (n2 * c0 - n0 * c2),
                             w_s * (n0 * c1 - n1 * c0)))
        v = radius * (w_r0 + u1 * tau)
        g0, g1, g2, q = terms((x0, x1, x2), (c0, c1, c2))
        gg = g0 * g0 + g1 * g1 + g2 * g2
        turn = w_s / math.sqrt(gg)
        bend = v * q / gg
        return np.array((v * c0, v * c1, v * c2, turn * (g1 * c2 - g2 * c1) - bend * g0,
                         turn * (g2 * c0 - g0 * c2) - bend * g1,
                         turn * (g0 * c1 - g1 * c0) - bend * g2))

    rate = w_s_peak + v_peak * float(np.linalg.norm(surface.normal_and_shape_operator(x)[1]))
    if not math.isfinite(rate) or rate * duration > MAX_STEPS * STEP_ANGLE:
        raise IntegrationError(
            f'a {duration:g} s segment turning the body frame at up to {rate:.3g} rad/s would '
            f'take more than {MAX_STEPS} steps (w_r = {w_r0:.3g} rad/s, w_s = {w_s0:.3g} rad/s, '
            f'u = ({u1:.3g}, {u2:.3g}) rad/s^2)')
    y = np.concatenate((x, gamma))
    if duration <= SINGLE_STEP_TIME and rate * duration <= SINGLE_STEP_ANGLE:
        a, b, c = _RK4
        k = np.empty((4, 6))
        for i in range(4):
            k[i] = rhs(y + duration * (a[i, :i] @ k[:i]), c[i] * duration)
        y = _project(surface, y + duration * (b @ k)) if rolls else _turned(y, fixed_normal,
                                                                            duration, b @ k)
        return y[:3], y[3:]
    a, b, c, e5, e3 = _dop853()
    stages = len(b)
    rows = [a[i, :i] for i in range(stages)]
    error_rows = np.stack((e5, e3))
    k = np.empty((stages + 1, 6))
    tau = 0.0
    h = min(MAX_STEP, STEP_ANGLE / rate) if rate > 0.0 else MAX_STEP
    k[0] = rhs(y, 0.0)
    for _ in range(MAX_STEPS):
        if not tau < duration:
            return y[:3], y[3:]
        h = min(h, MAX_STEP, duration - tau)
        if duration - tau - h < 1e-3 * h:
            h = duration - tau
        if h < MIN_STEP and h < duration - tau:
            raise IntegrationError(
                f'the integration step fell below {MIN_STEP:g} s at t = {tau:.6g} s of a '
                f'{duration:g} s segment (w_r = {w_r0:.3g} rad/s, w_s = {w_s0:.3g} rad/s, '
                f'u = ({u1:.3g}, {u2:.3g}) rad/s^2): the rates, the inputs or the curvature '
                'there are out of range')
        for i in range(1, stages):
            k[i] = rhs(y + h * (rows[i] @ k[:i]), tau + c[i] * h)
        increment = b @ k[:stages]
        y_new = (_project(surface, y + h * increment) if rolls
                 else _turned(y, fixed_normal, h, increment))
        k[stages] = rhs(y_new, tau + h)
        # Error estimate of the 8(5,3) pair (Hairer, Norsett and Wanner, section II.10).
        err5, err3 = (error_rows @ k).tolist()
        error = h * max(a * a / math.hypot(a, 0.1 * b) if a else 0.0
                        for a, b in zip(err5, err3)) / STEP_TOLERANCE
        factor = 10.0 if error == 0.0 else min(10.0, max(0.2, 0.9 * error ** -0.125))
        if not error <= 1.0:
            h *= factor if math.isfinite(factor) else 0.2
            continue
        y = y_new
        k[0] = k[stages]
        tau += h
        h *= factor
    if tau < duration:
        raise IntegrationError(f'a {duration:g} s segment needed more than {MAX_STEPS} '
                               f'integration steps (stopped at t = {tau:.6g} s)')
    return y[:3], y[3:]


def _turned(y: np.ndarray, n: Tuple[float, float, float], h: float,
            increment: np.ndarray) -> np.ndarray:
    """Step in place: x unchanged, gamma + h increment made tangent (n fixed) and unit."""
    gamma = y[3:] + h * increment[3:]
    gamma = gamma - float(gamma @ n) * np.array(n)
    return np.concatenate((y[:3], gamma / math.sqrt(float(gamma @ gamma))))


def integrate_segment(surface: Surface, radius: float, state: DiskState, u1: float, u2: float,
                      duration: float, closed_forms: bool = True,
                      residuals: Optional[List[float]] = None) -> DiskState:
    """
    Advance ``state`` by ``duration`` [s] under constant accelerations (u1, u2).

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m].
    state : DiskState
        Start state, on the invariant set.
    u1, u2 : float
        Rolling and steering accelerations [rad/s^2], constant over the segment.
    duration : float
        Segment length [s], >= 0.
    closed_forms : bool
        Use the exact solutions for turning in place and for geodesic rolling where available.
    residuals : list of float, optional
        If given, the invariant residual at the end of the segment is appended to it.

    Returns
    -------
    DiskState
        The state at the end of the segment, projected onto the invariant set.

    Raises
    ------
    IntegrationError
        If the segment needs steps shorter than MIN_STEP or more than MAX_STEPS (absurd rates
        or inputs), or the surface cannot be evaluated along the motion (overflow, a point
        where grad phi vanishes); one line.

    """
    if duration <= 0.0:
        return state
    w_r0, w_s0 = state.rolling_rate, state.steering_rate
    roll = w_r0 * duration + 0.5 * u1 * duration ** 2
    steer = w_s0 * duration + 0.5 * u2 * duration ** 2
    x, gamma = state.position, state.heading
    done = False
    if closed_forms and w_r0 == 0.0 and u1 == 0.0:
        gamma = _rotate_about(gamma, surface.normal(x), steer)
        done = True
    elif closed_forms and w_s0 == 0.0 and u2 == 0.0:
        flow = surface.geodesic_flow(x, gamma, radius * roll)
        if flow is not None:
            x, gamma = flow
            done = True
    if closed_forms and not done:
        kappa = surface.umbilic_curvature()
        if kappa is not None:
            x, gamma = umbilic_segment(kappa, radius, x, gamma, surface.normal(x), w_r0, w_s0,
                                       u1, u2, duration)
            done = True
    if done:
        x, gamma = project_state(surface, x, gamma)
    else:
        try:
            x, gamma = _explicit_rk_steps(surface, radius, x, gamma, w_r0, w_s0, u1, u2,
                                          duration)
        except (ArithmeticError, TypeError, ValueError) as error:
            # A user's phi may overflow, divide by zero or turn complex (Python floats).
            if isinstance(error, IntegrationError):
                raise
            raise IntegrationError(f'the {surface.kind} cannot be evaluated along the motion '
                                   f'({type(error).__name__}: {error})') from None
    if residuals is not None:
        residuals.append(max_invariant_residual(surface, x, gamma))
    return DiskState(x, gamma, w_r0 + u1 * duration, w_s0 + u2 * duration,
                     state.roll_angle + roll, state.steer_angle + steer)


def simulate(surface: Surface, radius: float, state: DiskState, segments: Iterable[Segment],
             sample_time: Optional[float] = None, closed_forms: bool = True) -> Trajectory:
    """
    Integrate a piecewise-constant input profile from ``state``.

    Parameters
    ----------
    surface, radius, state
        As for :func:`integrate_segment`; the profile starts at time 0.
    segments : iterable of Segment
        Contiguous or not; gaps between segments are integrated with zero input.
    sample_time : float, optional
        Also record samples every ``sample_time`` seconds (segment ends are always recorded).
    closed_forms : bool
        As for :func:`integrate_segment`.

    """
    residuals = [max_invariant_residual(surface, state.position, state.heading)]
    samples = [(0.0, state, (0.0, 0.0))]
    t = 0.0

    def advance(current: DiskState, t_now: float, u1: float, u2: float, until: float,
                duration: float) -> Tuple[DiskState, float]:
        # The rates are linear in the time since the segment's start: take them from there (and
        # w0 + u * duration at its end, as one integrate_segment call gives), not summed over
        # the sample steps or from until - t_now, whose round-off would leave a rate that the
        # profile brings back to zero at 1e-16 instead of 0 and so skip the closed forms.
        w_r0, w_s0, t0 = current.rolling_rate, current.steering_rate, t_now
        while t_now < until:
            step = until - t_now if sample_time is None else min(sample_time, until - t_now)
            current = integrate_segment(surface, radius, current, u1, u2, step, closed_forms,
                                        residuals)
            t_now = until if until - t_now - step <= 1e-12 else t_now + step
            elapsed = duration if t_now == until else t_now - t0
            current = replace(current, rolling_rate=w_r0 + u1 * elapsed,
                              steering_rate=w_s0 + u2 * elapsed)
            samples.append((t_now, current, (u1, u2)))
        return current, t_now

    for segment in segments:
        if segment.start > t:
            state, t = advance(state, t, 0.0, 0.0, segment.start, segment.start - t)
        samples[-1] = (samples[-1][0], samples[-1][1], (segment.u1, segment.u2))
        state, t = advance(state, t, segment.u1, segment.u2, segment.end, segment.duration)
    samples[-1] = (samples[-1][0], samples[-1][1], (0.0, 0.0))
    return Trajectory(
        times=np.array([s[0] for s in samples]),
        positions=np.array([s[1].position for s in samples]),
        headings=np.array([s[1].heading for s in samples]),
        rates=np.array([(s[1].rolling_rate, s[1].steering_rate) for s in samples]),
        inputs=np.array([s[2] for s in samples]),
        max_residual=float(max(residuals)),
        final=state,
    )
