"""
Smooth surfaces M = {x in R^3 : phi(x) = 0} on which the disk rolls.

Every surface gives phi, its gradient and Hessian, the unit normal ``n = grad phi / |grad phi|``
and ``N = dn/dx = (I - n n^T) H / |grad phi|`` (paper, section II), a projection onto M and the
distance from M. Closed-form geodesics (and the exact geodesic flow) are offered where they
exist (:meth:`Surface.closed_form_geodesic`); the geodesic solver of
:mod:`rolling_disk_ros.core.geodesics` finds one numerically on the others.

A surface kind is registered with
:func:`~rolling_disk_ros.core.surfaces.registry.register_surface` together with its parameter
specs, so that config files, node parameters and the command line all use one set of names. Every
kind also takes ``side``: ``outside`` (the default, n along +grad phi) or ``inside`` (a robot
in a pipe or tank touching M from the other side: phi, n and N change sign, the point set and
its geodesics do not; :class:`InsideSurface`)::

    >>> sphere = make_surface('sphere', {'radius': 2.0})
    >>> sphere.normal(np.array([0.0, 0.0, 2.0]))
    array([0., 0., 1.])
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
import math
from typing import ClassVar, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import MAX_COORDINATE
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic

#: Newton projection onto M stops when the first-order distance is below this [m].
PROJECTION_TOLERANCE = 1e-14
#: Newton projection gives up after this many iterations.
PROJECTION_MAX_ITERATIONS = 50
#: |n0 x nf| below this means coincident or antipodal points on a sphere.
PARALLEL_TOLERANCE = 1e-12
#: Range of every length parameter of a surface (radii, semi-axes) [m]: within it the products
#: phi and its derivatives form (squares of lengths, of offsets up to MAX_COORDINATE, and their
#: inverses) stay far from overflow and underflow.
LENGTH_RANGE = (1e-6, MAX_COORDINATE)
#: Range of every coordinate of a point parameter (centres, a point of a plane) [m].
POSITION_RANGE = (-MAX_COORDINATE, MAX_COORDINATE)
#: Vectors whose largest component is within this range are normalised without scaling
#: (their squared norm can neither overflow nor underflow).
UNSCALED_RANGE = (1e-150, 1e150)

#: The two sides of M a disk can touch: the normal along +grad phi, or along -grad phi.
OUTSIDE, INSIDE = 'outside', 'inside'
SIDES = (OUTSIDE, INSIDE)

ParameterValue = Union[float, Tuple[float, float, float], str]


@dataclass(frozen=True)
class ParameterSpec:
    """
    One named surface parameter: a scalar, a 3-vector, or a text, with its allowed range.

    The type follows the default: a float, a 3-tuple of floats, or a str (e.g. the expression of
    an implicit surface; node parameters of type string). A scalar must lie in [minimum,
    maximum], every component of a vector too; a ``direction`` vector is used only for its
    direction and may be any finite non-zero vector (it is normalised without overflow). A text
    with ``choices`` must be one of them.
    """

    name: str
    default: ParameterValue
    description: str
    unit: str = 'm'
    minimum: float = -math.inf
    maximum: float = math.inf
    direction: bool = False
    choices: Tuple[str, ...] = ()

    @property
    def is_vector(self) -> bool:
        """Whether the parameter is a 3-vector rather than a scalar."""
        return isinstance(self.default, tuple)

    @property
    def is_string(self) -> bool:
        """Whether the parameter is a text rather than a number or a 3-vector."""
        return isinstance(self.default, str)

    @property
    def positive(self) -> bool:
        """Whether only numbers > 0 are allowed."""
        return self.minimum > 0.0

    @property
    def allowed(self) -> str:
        """Return the allowed values in words, e.g. 'a finite number in [1e-06, 1e+06] m'."""
        if self.is_string:
            return ' | '.join(self.choices) if self.choices else 'a non-empty text'
        unit = '' if self.unit in ('', '1') else f' {self.unit}'
        if self.direction:
            return 'three finite numbers (a non-zero vector)'
        span = f'in [{self.minimum:g}, {self.maximum:g}]{unit}'
        return f'three finite numbers, each {span}' if self.is_vector else \
            f'a finite number {span}'


def length_spec(name: str, default: float, description: str) -> ParameterSpec:
    """Return the spec of a length parameter [m] within :data:`LENGTH_RANGE`."""
    return ParameterSpec(name, default, description, 'm', *LENGTH_RANGE)


def position_spec(name: str, default: Tuple[float, float, float],
                  description: str) -> ParameterSpec:
    """Return the spec of a point parameter [m], coordinates within :data:`POSITION_RANGE`."""
    return ParameterSpec(name, default, description, 'm', *POSITION_RANGE)


def safe_unit(name: str, vector: Sequence[float]) -> np.ndarray:
    """
    Return vector / |vector| for any finite non-zero 3-vector, without overflow or underflow.

    A vector whose largest component is outside :data:`UNSCALED_RANGE` is scaled by it first,
    so (0, 0, 1e300) and (1e-300, 0, 0) have the unit vectors they point along; others are
    divided by their norm directly (a unit vector stays the same to the last bit).

    Raises
    ------
    InvalidParameterError
        A zero or non-finite vector, naming ``name``.

    """
    v = np.asarray(vector, dtype=float)
    largest = float(np.max(np.abs(v))) if v.shape == (3,) else math.nan
    if not (math.isfinite(largest) and largest > 0.0):
        raise InvalidParameterError(name, tuple(np.ravel(v).tolist()),
                                    'three finite numbers (a non-zero vector)')
    if not UNSCALED_RANGE[0] < largest < UNSCALED_RANGE[1]:
        v = v / largest
    return v / math.sqrt(float(v @ v))


def unit(v: np.ndarray) -> np.ndarray:
    """Return v / |v| (v of shape (3,), nonzero; no scaling: see :func:`safe_unit`)."""
    return v / math.sqrt(float(v @ v))


class Surface(abc.ABC):
    """An implicit smooth surface phi(x) = 0 with a non-vanishing gradient on it."""

    #: The registered name of the surface kind.
    kind: ClassVar[str] = ''
    #: The parameters that define this kind, in order (``side`` is common to all kinds).
    parameters: ClassVar[Tuple[ParameterSpec, ...]] = ()
    #: Which side of M the disk touches (:class:`InsideSurface` is the other one).
    side: ClassVar[str] = OUTSIDE

    @abc.abstractmethod
    def phi(self, x: np.ndarray) -> np.ndarray:
        """Evaluate phi at points ``x`` of shape (..., 3); returns shape (...)."""

    @abc.abstractmethod
    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Return grad phi at points of shape (..., 3), shape (..., 3)."""

    @abc.abstractmethod
    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Return the Hessian of phi at one point ``x`` of shape (3,), shape (3, 3)."""

    def hessians(self, x: np.ndarray) -> np.ndarray:
        """
        Hessians at points of shape (..., 3), shape (..., 3, 3); loops over :meth:`hessian`.

        Kinds override it with a vectorised formula; the numerical geodesic solver uses it.
        """
        x = np.asarray(x, dtype=float)
        flat = x.reshape(-1, 3)
        return np.array([self.hessian(p) for p in flat]).reshape(x.shape + (3,))

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """
        Return v^T H(x) v at points x and vectors v of shape (..., 3), shape (...).

        The numerical geodesic solver's hot path (its acceleration is -v^T H v grad phi /
        |grad phi|^2); kinds with a cheaper formula than :meth:`hessians` override it.
        """
        return np.einsum('...i,...ij,...j->...', v, self.hessians(x), v)

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """
        Return grad phi and v^T H v at one point as Python floats ``(g0, g1, g2, q)``.

        The integrator's hot path (one point, many times): kinds override it with scalar
        arithmetic, which costs a tenth of the numpy calls it replaces; this default calls
        :meth:`gradient` and :meth:`hessian_quadratic`.
        """
        x, v = np.asarray(x, dtype=float), np.asarray(v, dtype=float)
        g0, g1, g2 = self.gradient(x).tolist()
        return g0, g1, g2, float(self.hessian_quadratic(x, v))

    @abc.abstractmethod
    def describe(self) -> Dict[str, object]:
        """Return ``{'kind': ..., <parameter>: value, ...}`` as plain Python values."""

    def normal(self, x: np.ndarray) -> np.ndarray:
        """Return the unit normal n(x) = grad phi / |grad phi| at points of shape (..., 3)."""
        g = self.gradient(x)
        return g / np.linalg.norm(g, axis=-1, keepdims=True)

    def shape_operator(self, x: np.ndarray) -> np.ndarray:
        """N(x) = dn/dx = (I - n n^T) H(x) / |grad phi| at one point, shape (3, 3) [1/m]."""
        g = self.gradient(x)
        norm = math.sqrt(float(g @ g))
        n = g / norm
        h = self.hessian(x)
        return (h - np.outer(n, n @ h)) / norm

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``(n(x), N(x))`` at one point in one pass (the integrator's hot path)."""
        g = self.gradient(x)
        norm = math.sqrt(float(g @ g))
        n = g / norm
        h = self.hessian(x)
        return n, (h - np.outer(n, n @ h)) / norm

    def normal_curvature(self, x: np.ndarray, gamma: np.ndarray) -> float:
        """Return kappa_n = gamma^T N(x) gamma, the normal curvature along a unit tangent [1/m]."""
        return float(gamma @ self.shape_operator(x) @ gamma)

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Distance of points (..., 3) from M [m]; first order |phi| / |grad phi| by default."""
        return np.abs(self.phi(x)) / np.linalg.norm(self.gradient(x), axis=-1)

    def project(self, x: np.ndarray) -> np.ndarray:
        """
        Closest-point projection of one point onto M by Newton steps along grad phi.

        Raises
        ------
        PlanningError
            If the iteration does not converge (the point is too far from M).

        """
        y = np.array(x, dtype=float)
        for _ in range(PROJECTION_MAX_ITERATIONS):
            g = self.gradient(y)
            gg = float(g @ g)
            value = float(self.phi(y))
            if gg == 0.0 or not math.isfinite(value):
                break
            step = value / gg
            y = y - step * g
            if abs(step) * math.sqrt(gg) <= PROJECTION_TOLERANCE * (1.0 + float(abs(y).max())):
                return y
        raise PlanningError(f'cannot project point {list(np.round(x, 6))} onto the {self.kind}')

    def closed_form_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                             samples: int = 65) -> Optional[Geodesic]:
        """
        Shortest geodesic from x0 to xf (both on M) in closed form; ``heading`` breaks ties.

        None where the kind has no closed form: then
        :func:`rolling_disk_ros.core.geodesics.shortest_geodesic` solves for one. A surface
        never calls the solver itself (the solver is written against this class).
        """
        return None

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """
        Exact point and tangent after arc length ``s`` along the geodesic (x, gamma).

        Returns None where no closed form exists; the integrator then integrates (4)-(5).
        """
        return None

    def umbilic_curvature(self) -> Optional[float]:
        """
        Return kappa [1/m] if N(x) = kappa (I - n n^T) on all of M (a plane or a sphere).

        None for every other kind: only then does the integrator use the exact rotation of
        :mod:`rolling_disk_ros.core.model.umbilic` for rolling and steering at once.
        """
        return None


#: The parameter every kind has besides its own: which side of M the disk touches.
SIDE_PARAMETER = ParameterSpec(
    'side', OUTSIDE, 'side of M the disk touches: outside (normal n along +grad phi) or inside '
    '(n along -grad phi: the inside of a pipe or tank)', unit='1', choices=SIDES)


class InsideSurface(Surface):
    """
    M touched from the other side: phi, grad phi, its Hessian, n and N of ``outside`` negated.

    A robot inside a pipe or tank has its body normal pointing into the pipe, -grad phi / |grad
    phi|. Negating phi negates n and the shape operator N = dn/dx together, so (4)-(7) keep
    their form in the flipped body frame: w_s turns the disk counter-clockwise about the new n,
    the normal curvature gamma^T N gamma changes sign (negative on the inside of a sphere) and so
    does g . n. The point set, the distance, the projection and the geodesics (geometric) are
    those of ``outside``, whose closed forms are used unchanged.

    Attributes
    ----------
    outside : Surface
        The same surface with its own orientation (``side: outside``).

    """

    side = INSIDE

    def __init__(self, outside: Surface) -> None:
        self.outside = outside
        self.kind = outside.kind  # type: ignore[misc]
        self.parameters = outside.parameters  # type: ignore[misc]

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters of ``outside`` and ``'side': 'inside'``."""
        return {**self.outside.describe(), SIDE_PARAMETER.name: INSIDE}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """-phi of ``outside``."""
        return -self.outside.phi(x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """-grad phi of ``outside``."""
        return -self.outside.gradient(x)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Minus the Hessian of ``outside``."""
        return -self.outside.hessian(x)

    def hessians(self, x: np.ndarray) -> np.ndarray:
        """Minus the Hessians of ``outside``."""
        return -self.outside.hessians(x)

    def normal(self, x: np.ndarray) -> np.ndarray:
        """-n of ``outside``."""
        return -self.outside.normal(x)

    def shape_operator(self, x: np.ndarray) -> np.ndarray:
        """-N of ``outside``."""
        return -self.outside.shape_operator(x)

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``(-n, -N)`` of ``outside``."""
        n, shape = self.outside.normal_and_shape_operator(x)
        return -n, -shape

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Minus v^T H v of ``outside``."""
        return -self.outside.hessian_quadratic(x, v)

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Minus grad phi and v^T H v of ``outside``, as floats."""
        g0, g1, g2, q = self.outside.gradient_and_quadratic(x, v)
        return -g0, -g1, -g2, -q

    def normal_curvature(self, x: np.ndarray, gamma: np.ndarray) -> float:
        """Return -kappa_n of ``outside``."""
        return -self.outside.normal_curvature(x, gamma)

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Distance from M, as ``outside``."""
        return self.outside.distance(x)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Projection onto M, as ``outside``."""
        return self.outside.project(x)

    def closed_form_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                             samples: int = 65) -> Optional[Geodesic]:
        """Closed-form geodesic, as ``outside`` (geodesics do not depend on the side)."""
        return self.outside.closed_form_geodesic(x0, xf, heading, samples)

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """Geodesic flow, as ``outside`` (None where it has no closed form)."""
        return self.outside.geodesic_flow(x, gamma, s)

    def umbilic_curvature(self) -> Optional[float]:
        """Minus that of ``outside`` (None if it has none)."""
        kappa = self.outside.umbilic_curvature()
        return None if kappa is None else -kappa
