"""
The robot model: a magnetic-adhesion rolling disk's physical parameters, limits and magnet.

:class:`RobotParameters` holds what the command bridge's torque law
(:mod:`rolling_disk_ros.core.robot.actuation`), the plan feasibility search
(:mod:`rolling_disk_ros.core.feasibility.phase_time`) and the dynamic model
(:mod:`rolling_disk_ros.core.robot.contact_dynamics`) share; its field names are the node parameter
names. The magnet (:class:`MagnetModel`) follows F(I) = F_sat tanh(k I^2 / F_sat): k I^2 for
small currents (force proportional to B^2, B to the current), saturating at F_sat.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math
from typing import Callable, Optional, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError


def check_number(name: str, value: float, allowed: str, ok: Callable[[float], bool]) -> float:
    """Return ``value`` as a float if finite and ``ok``; else raise InvalidParameterError."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, allowed) from None
    if not (math.isfinite(number) and ok(number)):
        raise InvalidParameterError(name, value, allowed)
    return number


@dataclass(frozen=True)
class MagnetModel:
    """
    Electromagnet force as a function of coil current, F(I) = F_sat tanh(k I^2 / F_sat).

    For small currents F = k I^2 (pole flux proportional to the current, force to its square;
    B = mu0 N I / (2 g) and F = B^2 A / mu0 give k = mu0 N^2 A / (4 g^2) for a U-core with pole
    area A and air gap g); the iron saturates and the force levels off at F_sat.

    Attributes
    ----------
    gain : float
        k [N/A^2], > 0.
    saturation_force : float
        F_sat [N], > 0.

    """

    gain: float
    saturation_force: float

    def __post_init__(self) -> None:
        """Validate both constants."""
        check_number('magnet_gain', self.gain, 'a finite number > 0 [N/A^2]', lambda v: v > 0.0)
        check_number('magnet_saturation_force', self.saturation_force,
                     'a finite number > 0 [N]', lambda v: v > 0.0)

    def force(self, current: float) -> float:
        """Pull force [N] at coil current ``current`` [A] (either sign: F depends on I^2)."""
        return self.saturation_force * math.tanh(self.gain * current * current
                                                 / self.saturation_force)

    def current(self, force: float) -> float:
        """
        Coil current [A] >= 0 giving ``force`` [N]: sqrt(F_sat atanh(F / F_sat) / k).

        Raises
        ------
        ValueError
            If ``force`` is negative or not below the saturation force.

        """
        if not 0.0 <= force < self.saturation_force:
            raise ValueError(f'magnet force {force!r} N is outside [0, {self.saturation_force}) N')
        return math.sqrt(self.saturation_force * math.atanh(force / self.saturation_force)
                         / self.gain)


@dataclass(frozen=True, eq=False)
class RobotParameters:
    """
    Physical parameters and limits of a magnetic-adhesion rolling robot (SI units).

    The field names are the command bridge's node parameter names; every error names the field.

    Attributes
    ----------
    mass : float
        m [kg], > 0.
    disk_radius : float
        r [m], > 0.
    friction_coefficient : float
        Static mu of the tread on the surface, > 0.
    gravity : ndarray, shape (3,)
        g in the odom frame [m/s^2].
    max_wheel_torque, max_steer_torque : float
        Torque limits [N m], > 0.
    max_magnet_force : float
        Largest magnet pull [N], > 0 and below ``magnet.saturation_force``.
    magnet : MagnetModel
        Force-current map of the electromagnet.
    safety_factor : float
        SF >= 1 applied to the required magnet force.
    wheel_inertia, steer_inertia : float, optional
        I_a about the axle and I_s about the normal [kg m^2], > 0; None (or 0.0) gives the solid
        disk values m r^2 / 2 and m r^2 / 4.
    rolling_resistance_arm : float
        Lever arm f_rr of the normal force [m], >= 0 (steel on steel 0.5 mm, plastic 2 mm).
    contact_patch_radius : float
        Radius a_patch of the contact patch for the pivot-scrub torque [m], >= 0.
    friction_smoothing_rate : float
        w_e of the smooth sign tanh(w / w_e) of both resistances [rad/s], > 0.
    kinetic_friction_coefficient : float, optional
        Kinetic mu_k of the tread while it slips, in (0, ``friction_coefficient``]; None gives
        mu_k = mu_s. Only the dynamic model uses it (the bridge plans for sticking).
    friction_compensation : float
        Share c in [0, 1] of both resistances the command bridge's torque law compensates
        (1: all, the exact inverse of the sticking model). Below 1 the law stays dissipative
        while the real resistances are at least c times the believed ones (a magnet weaker
        than believed: docs/command_bridge.md). The dynamic model ignores it.

    """

    mass: float
    disk_radius: float
    friction_coefficient: float
    gravity: np.ndarray
    max_wheel_torque: float
    max_steer_torque: float
    max_magnet_force: float
    magnet: MagnetModel
    safety_factor: float = 1.25
    wheel_inertia: Optional[float] = None
    steer_inertia: Optional[float] = None
    rolling_resistance_arm: float = 0.0
    contact_patch_radius: float = 0.0
    friction_smoothing_rate: float = 0.01
    kinetic_friction_coefficient: Optional[float] = None
    friction_compensation: float = 1.0

    def __post_init__(self) -> None:
        """Validate every field, fill in the solid-disk inertias and mu_k."""
        positive = 'a finite number > 0'
        for name, unit in (('mass', 'kg'), ('disk_radius', 'm'), ('friction_coefficient', ''),
                           ('max_wheel_torque', 'N m'), ('max_steer_torque', 'N m'),
                           ('max_magnet_force', 'N'), ('friction_smoothing_rate', 'rad/s')):
            check_number(name, getattr(self, name), f'{positive} {unit}'.strip(),
                         lambda v: v > 0.0)
        for name in ('rolling_resistance_arm', 'contact_patch_radius'):
            check_number(name, getattr(self, name), 'a finite number >= 0 m', lambda v: v >= 0.0)
        check_number('safety_factor', self.safety_factor, 'a finite number >= 1',
                     lambda v: v >= 1.0)
        check_number('friction_compensation', self.friction_compensation,
                     'a finite number in [0, 1]', lambda v: 0.0 <= v <= 1.0)
        if self.max_magnet_force >= self.magnet.saturation_force:
            raise InvalidParameterError(
                'max_magnet_force', self.max_magnet_force,
                f'below magnet_saturation_force = {self.magnet.saturation_force} N')
        mu_s = self.friction_coefficient
        if self.kinetic_friction_coefficient is None:
            object.__setattr__(self, 'kinetic_friction_coefficient', float(mu_s))
        else:
            check_number('kinetic_friction_coefficient', self.kinetic_friction_coefficient,
                         f'a finite number in (0, friction_coefficient = {mu_s:g}]',
                         lambda v: 0.0 < v <= mu_s)
        g = np.asarray(self.gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InvalidParameterError('gravity', self.gravity, 'three finite numbers [m/s^2]')
        object.__setattr__(self, 'gravity', g)
        mr2 = self.mass * self.disk_radius ** 2
        for name, default in (('wheel_inertia', 0.5 * mr2), ('steer_inertia', 0.25 * mr2)):
            value = getattr(self, name)
            if value is None or value == 0.0:
                object.__setattr__(self, name, default)
            else:
                check_number(name, value, 'a finite number > 0 kg m^2 (0.0: solid disk)',
                             lambda v: v > 0.0)

    @cached_property
    def gravity_components(self) -> Tuple[float, float, float]:
        """Gravity as three floats (g_x, g_y, g_z) [m/s^2], for the scalar torque law."""
        g0, g1, g2 = self.gravity.tolist()
        return g0, g1, g2

    @cached_property
    def rolling_inertia(self) -> float:
        """
        I_a + m r^2 [kg m^2]: the wheel's inertia with the robot's mass rolling on it.

        What the wheel torque accelerates while the contact sticks (the bridge's law, the
        sticking dynamic model, the reachability's loads).
        """
        return self.wheel_inertia + self.mass * self.disk_radius * self.disk_radius
