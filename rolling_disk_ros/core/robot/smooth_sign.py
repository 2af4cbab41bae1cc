"""
The resistances' smooth sign, and the sign that compensates one under a torque held for a period.

Both resistances of the torque law (:mod:`rolling_disk_ros.core.robot.torque_law`), the rolling
resistance and the pivot scrub, act along sgn_e(w) = tanh(w / w_e) of their rate (w_e =
``friction_smoothing_rate``), which makes them vanish continuously at rest. A torque held for an
output period sweeps the rate through an interval: :func:`mean_smooth_sign` is the mean of
sgn_e over it, :func:`held_sign` the sign that ends the period at the commanded rate despite
the stiffness the resistance gives the rate near rest (docs/dynamics.md).
"""

from __future__ import annotations

import math
from typing import Union

import numpy as np

#: Spreads of the averaged smooth sign below this (in units of w_e) take its midpoint value:
#: the mean differs from it by at most spread^2 / 9 (tanh'' <= 0.77, over 6).
MIN_SIGN_SPREAD = 1e-5
#: :func:`held_sign` takes the mean of tanh over the sweep when the stiffness there times the
#: period, a T, is below this (the lag it corrects is of the order (a T)^2 / 12 of the rate
#: swept, and a T s T^2 / (12 I) from the gravity torque's change: below 1e-13) ...
STIFF_HOLD = 1e-6
#: ... its RK4 substeps keep h x (the largest stiffness over the sweep) below this
#: (RK4 is unstable beyond 2.8; at 0.25 it leaves about 1e-5 of the rate swept) ...
HOLD_STEP = 0.25
#: ... and are at most this many per period (a stiffer resistance than that, at that period,
#: is compensated less exactly) ...
MAX_HOLD_STEPS = 64
#: ... Newton's iterations stop when the end rate misses by less than this share of the rate
#: swept (it converges quadratically: two or three iterations) ...
HOLD_RATE_TOLERANCE = 1e-12
#: ... or after this many.
HOLD_ITERATIONS = 6
#: A scalar, or an array of many samples (every function of the torque law takes either).
Values = Union[float, np.ndarray]


def smooth_sign(rate: Values, smoothing_rate: float) -> Values:
    """tanh(rate / smoothing_rate): the sign of ``rate``, continuous through zero."""
    return np.tanh(rate / smoothing_rate)


def mean_smooth_sign(rate: float, spread: float, smoothing_rate: float) -> float:
    """
    Mean of tanh(w / w_e) over w in [rate - spread, rate + spread] (a float).

    The rates a constant acceleration sweeps through while a torque is held:
    (w_e / 2 h) [ln cosh((w + h) / w_e) - ln cosh((w - h) / w_e)], written with
    ln cosh x = |x| + ln(1 + exp(-2 |x|)) - ln 2 so that nothing overflows or cancels; spreads
    below MIN_SIGN_SPREAD w_e take the midpoint value tanh(w / w_e) (an error below 1e-10).
    """
    x, h = rate / smoothing_rate, abs(spread) / smoothing_rate
    if h < MIN_SIGN_SPREAD:
        return math.tanh(x)
    hi, lo = abs(x + h), abs(x - h)
    return (hi - lo + math.log1p(math.exp(-2.0 * hi)) - math.log1p(math.exp(-2.0 * lo))) \
        / (2.0 * h)


def held_sign(inertia: float, resistance: float, rate: float, u: float, hold: float,
              smoothing_rate: float, need_slope: float = 0.0) -> float:
    """
    Return the sign m to compensate R tanh(w / w_e) with, a torque held for T = 2 ``hold``.

    A resistance R tanh(w / w_e) makes the rate stiff: with the held torque tau = I u + R m
    (plus terms that do not depend on the rate), the rate follows I w' = I u + R (m -
    tanh(w / w_e)), whose stiffness R sech^2(w / w_e) / (I w_e) reaches thousands per second at
    rest (the 2 kg wall robot's pivot scrub: 6500 / s). Within the period the rate then falls
    behind the sweep w0 + u t, and what is left at the end of a turn is held against the scrub
    for the whole roll after it. The other needs of the channel change over the period too
    (the gravity torque -m r (g . gamma) while the disk turns): the torque held at their mean
    leaves the rate the excursion -``need_slope`` (t - T / 2) / I, which the stiffness turns into
    a net drift of the order a ``need_slope`` T^3 / (12 I) per period, of one sign all through a
    turn. m is solved so that the period ends exactly at w0 + u T, w0 = ``rate`` - u ``hold``
    the rate at its start, under I w' = I u + R (m - tanh(w / w_e)) - ``need_slope`` (t -
    T / 2): Newton's method on m, the rate and its
    sensitivity to m integrated with RK4 substeps that keep h x stiffness <= HOLD_STEP, from
    the mean of tanh over the sweep (:func:`mean_smooth_sign`).

    Parameters
    ----------
    inertia : float
        I [kg m^2] > 0 (I_a + m r^2 for the wheel of a sticking disk, I_s for the steering).
    resistance : float
        R [N m] >= 0 (f [F_c]_+ or (2/3) mu [F_c]_+ a).
    rate : float
        The rate in the middle of the period [rad/s].
    u : float
        The commanded acceleration [rad/s^2].
    hold : float
        Half the period [s], > 0.
    smoothing_rate : float
        w_e [rad/s].
    need_slope : float
        Rate of change of the channel's other torque needs over the period [N m/s].

    """
    spread = u * hold
    mean = mean_smooth_sign(rate, spread, smoothing_rate)
    if resistance == 0.0 or (spread == 0.0 and need_slope == 0.0):
        return mean
    period = 2.0 * hold
    start, target = rate - spread, rate + spread
    # The stiffness is largest where the sweep comes closest to w = 0.
    nearest = 0.0 if start * target <= 0.0 else min(abs(start), abs(target))
    slope_of_sign = 1.0 - math.tanh(nearest / smoothing_rate) ** 2
    gain = resistance / inertia
    stiffness = gain / smoothing_rate * slope_of_sign
    if stiffness * period <= STIFF_HOLD:
        # tanh is constant over the sweep: its mean is the answer, whatever need_slope.
        return mean
    steps = min(max(math.ceil(stiffness * period / HOLD_STEP), 2), MAX_HOLD_STEPS)
    h = period / steps
    drift = need_slope / inertia
    scale = abs(2.0 * spread) + abs(drift) * period * period
    sign = mean
    for _ in range(HOLD_ITERATIONS):
        w, sensitivity = start, 0.0
        for step in range(steps):
            t0 = step * h - hold
            k_w, k_s = [], []
            for c in (0.0, 0.5, 0.5, 1.0):
                ww = w + c * h * (k_w[-1] if k_w else 0.0)
                ss = sensitivity + c * h * (k_s[-1] if k_s else 0.0)
                t = math.tanh(ww / smoothing_rate)
                k_w.append(u + gain * (sign - t) - drift * (t0 + c * h))
                k_s.append(gain * (1.0 - (1.0 - t * t) / smoothing_rate * ss))
            w += h * (k_w[0] + 2.0 * k_w[1] + 2.0 * k_w[2] + k_w[3]) / 6.0
            sensitivity += h * (k_s[0] + 2.0 * k_s[1] + 2.0 * k_s[2] + k_s[3]) / 6.0
        miss = w - target
        sign -= miss / sensitivity
        if abs(miss) <= HOLD_RATE_TOLERANCE * scale:
            break
    return sign
