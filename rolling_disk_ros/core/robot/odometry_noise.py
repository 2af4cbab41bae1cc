"""
Measurement noise for the simulator's odometry: Gaussian errors of position and heading.

The simulated sensor reports the contact point moved in the tangent plane by two independent
Gaussian errors of standard deviation ``position_std`` (along the heading gamma and along
sigma = n x gamma) and the heading turned about the normal n by a Gaussian angle of standard
deviation ``heading_std``. The draws are bounded at :data:`MAX_SIGMAS` standard deviations
(a Gaussian tail beyond is not worth a coordinate out of range), and the result is always
finite: the state itself is what the simulator checked before.
"""

import math
from typing import Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError

#: Draws are clipped to this many standard deviations.
MAX_SIGMAS = 6.0
#: Largest standard deviations accepted [m], [rad].
MAX_POSITION_STD = 1.0
MAX_HEADING_STD = math.pi


class OdometryNoise:
    """
    Seeded Gaussian position and heading errors.

    Parameters
    ----------
    position_std : float
        Standard deviation of each tangent component of the position error [m], in
        [0, MAX_POSITION_STD].
    heading_std : float
        Standard deviation of the heading error about the normal [rad], in [0, pi].
    seed : int
        Seed of the generator (the same seed gives the same errors).

    """

    def __init__(self, position_std: float, heading_std: float, seed: int) -> None:
        for name, value, high in (('position_std', position_std, MAX_POSITION_STD),
                                  ('heading_std', heading_std, MAX_HEADING_STD)):
            if not (math.isfinite(value) and 0.0 <= value <= high):
                raise InvalidParameterError(name, value, f'a number in [0, {high:g}]')
        self._position_std = float(position_std)
        self._heading_std = float(heading_std)
        self._rng = np.random.default_rng(int(seed))

    @property
    def enabled(self) -> bool:
        """Whether any of the standard deviations is nonzero."""
        return self._position_std > 0.0 or self._heading_std > 0.0

    def perturb(self, position: np.ndarray, heading: np.ndarray,
                normal: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the measured (position [m], heading), shapes (3,), from the true ones.

        ``heading`` and ``normal`` are the unit heading gamma and the unit surface normal n
        at ``position`` (orthogonal); the measured heading stays a unit vector orthogonal to n.
        """
        gamma = np.asarray(heading, dtype=float)
        n = np.asarray(normal, dtype=float)
        sigma = np.cross(n, gamma)
        draws = np.clip(self._rng.standard_normal(3), -MAX_SIGMAS, MAX_SIGMAS)
        measured = np.asarray(position, dtype=float) + self._position_std * (
            draws[0] * gamma + draws[1] * sigma)
        angle = self._heading_std * draws[2]
        turned = math.cos(angle) * gamma + math.sin(angle) * sigma
        if not (np.all(np.isfinite(measured)) and np.all(np.isfinite(turned))):
            return np.asarray(position, dtype=float), gamma
        return measured, turned
