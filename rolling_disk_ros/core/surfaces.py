"""
Smooth surfaces M = {x in R^3 : phi(x) = 0} on which the disk rolls.

Every surface gives phi, its gradient and Hessian, the unit normal ``n = grad phi / |grad phi|``
and ``N = dn/dx = (I - n n^T) H / |grad phi|`` (paper, section II), a projection onto M and the
distance from M. Closed-form geodesics (and the exact geodesic flow) are offered where they
exist; the planner uses them, and other surfaces get a numerical geodesic instead.

A surface kind is registered with :func:`register_surface` together with its parameter specs,
so that config files, node parameters and the command line all use one set of names. Every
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
from typing import ClassVar, Dict, Mapping, Optional, Sequence, Tuple, Type, Union

import numpy as np

from rolling_disk_ros.core.arc import Geodesic
from rolling_disk_ros.core.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.limits import MAX_COORDINATE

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


def _unit(v: np.ndarray) -> np.ndarray:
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

    def shortest_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                          samples: int = 65) -> Geodesic:
        """
        Shortest geodesic from x0 to xf (both on M); ``heading`` breaks ties.

        The base class has no closed form: it runs the numerical solver
        :func:`rolling_disk_ros.core.geodesic.shortest_geodesic` (PlanningError if it finds
        none). That module is imported here, on first use: it imports scipy.integrate (about a
        second), which the closed forms never need; it depends on this one for types only.
        """
        from rolling_disk_ros.core.geodesic import shortest_geodesic
        return shortest_geodesic(self, x0, xf, heading, samples)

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
        :mod:`rolling_disk_ros.core.umbilic` for rolling and steering at once.
        """
        return None


_REGISTRY: Dict[str, Type[Surface]] = {}

#: The parameter every kind has besides its own: which side of M the disk touches.
SIDE_PARAMETER = ParameterSpec(
    'side', OUTSIDE, 'side of M the disk touches: outside (normal n along +grad phi) or inside '
    '(n along -grad phi: the inside of a pipe or tank)', unit='1', choices=SIDES)


def register_surface(cls: Type[Surface]) -> Type[Surface]:
    """Class decorator adding a surface kind to the registry used by :func:`make_surface`."""
    _REGISTRY[cls.kind] = cls
    return cls


def surface_kinds() -> Tuple[str, ...]:
    """Names of the registered surface kinds."""
    return tuple(sorted(_REGISTRY))


def surface_parameters(kind: str) -> Tuple[ParameterSpec, ...]:
    """Parameter specs of a surface kind, ``side`` last (InvalidParameterError if unknown)."""
    return _surface_class(kind).parameters + (SIDE_PARAMETER,)


def _surface_class(kind: str) -> Type[Surface]:
    try:
        return _REGISTRY[kind]
    except KeyError:
        raise InvalidParameterError('surface', kind, ' | '.join(surface_kinds())) from None


def _coerce(spec: ParameterSpec, value: object) -> ParameterValue:
    if spec.is_string:
        if not isinstance(value, str) or not value.strip():
            raise InvalidParameterError(spec.name, value, spec.allowed)
        if spec.choices and value not in spec.choices:
            raise InvalidParameterError(spec.name, value, spec.allowed)
        return value
    if spec.is_vector:
        try:
            vector = tuple(float(v) for v in value)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise InvalidParameterError(spec.name, value, spec.allowed) from None
        if len(vector) != 3 or not all(math.isfinite(v) for v in vector):
            raise InvalidParameterError(spec.name, value, spec.allowed)
        if spec.direction:
            safe_unit(spec.name, vector)
        elif not all(spec.minimum <= v <= spec.maximum for v in vector):
            raise InvalidParameterError(spec.name, value, spec.allowed)
        return vector  # type: ignore[return-value]
    try:
        scalar = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameterError(spec.name, value, spec.allowed) from None
    if not (math.isfinite(scalar) and spec.minimum <= scalar <= spec.maximum):
        raise InvalidParameterError(spec.name, value, spec.allowed)
    return scalar


def make_surface(kind: str, params: Optional[Mapping[str, object]] = None) -> Surface:
    """
    Build a surface of a registered kind from named parameters.

    Parameters
    ----------
    kind : str
        One of :func:`surface_kinds`, e.g. 'plane' or 'sphere'.
    params : mapping, optional
        Parameter name to value (scalars, or 3-sequences for vectors). Missing ones take their
        defaults; unknown names are rejected. ``side: inside`` returns the
        :class:`InsideSurface` of the kind.

    Raises
    ------
    InvalidParameterError
        Unknown kind, unknown parameter name, or a value out of range.

    """
    cls = _surface_class(kind)
    given = dict(params or {})
    specs = {spec.name: spec for spec in surface_parameters(kind)}
    unknown = sorted(set(given) - set(specs))
    if unknown:
        raise InvalidParameterError(f'{kind} parameter', unknown[0], ', '.join(specs))
    values = {name: _coerce(spec, given.get(name, spec.default)) for name, spec in specs.items()}
    side = values.pop(SIDE_PARAMETER.name)
    surface = cls(**values)  # type: ignore[call-arg]
    return InsideSurface(surface) if side == INSIDE else surface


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

    def shortest_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                          samples: int = 65) -> Geodesic:
        """Shortest geodesic, as ``outside`` (geodesics do not depend on the side)."""
        return self.outside.shortest_geodesic(x0, xf, heading, samples)

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """Geodesic flow, as ``outside`` (None where it has no closed form)."""
        return self.outside.geodesic_flow(x, gamma, s)

    def umbilic_curvature(self) -> Optional[float]:
        """Minus that of ``outside`` (None if it has none)."""
        kappa = self.outside.umbilic_curvature()
        return None if kappa is None else -kappa


@register_surface
class Plane(Surface):
    """The plane through ``point`` with normal ``normal`` (need not be unit): phi = n.(x - p)."""

    kind = 'plane'
    parameters = (
        position_spec('point', (0.0, 0.0, 0.0), 'a point of the plane'),
        ParameterSpec('normal', (0.0, 0.0, 1.0), 'normal direction, need not be unit', unit='1',
                      direction=True),
    )

    def __init__(self, point: Sequence[float] = (0.0, 0.0, 0.0),
                 normal: Sequence[float] = (0.0, 0.0, 1.0)) -> None:
        self.point = np.asarray(point, dtype=float)
        self.unit_normal = safe_unit('normal', normal)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'point': self.point.tolist(),
                'normal': self.unit_normal.tolist()}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """Signed distance n.(x - p)."""
        return (np.asarray(x) - self.point) @ self.unit_normal

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Constant unit normal."""
        return np.broadcast_to(self.unit_normal, np.shape(x)).copy()

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Zero."""
        return np.zeros((3, 3))

    def normal(self, x: np.ndarray) -> np.ndarray:
        """Return the unit normal, the same at every point."""
        return self.unit_normal.copy() if np.shape(x) == (3,) else self.gradient(x)

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Zero (H = 0), shape (...)."""
        return np.zeros(np.shape(v)[:-1])

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return n and N = 0."""
        return self.unit_normal, np.zeros((3, 3))

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return the unit normal and 0 (H = 0)."""
        n0, n1, n2 = self.unit_normal.tolist()
        return n0, n1, n2, 0.0

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance |n.(x - p)|."""
        return np.abs(self.phi(x))

    def project(self, x: np.ndarray) -> np.ndarray:
        """Exact orthogonal projection."""
        x = np.asarray(x, dtype=float)
        return x - float(self.phi(x)) * self.unit_normal

    def shortest_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                          samples: int = 65) -> Geodesic:
        """Return the straight segment (zero length and tangent ``heading`` if x0 = xf)."""
        delta = xf - x0
        length = float(np.linalg.norm(delta))
        tangent = delta / length if length > 0.0 else _unit(heading)
        s = np.linspace(0.0, 1.0, samples)[:, None]
        points = x0 + s * delta
        return Geodesic(length, tangent, tangent.copy(), points, np.tile(tangent, (samples, 1)))

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Straight line: x + s gamma, gamma unchanged."""
        return x + s * gamma, gamma

    def umbilic_curvature(self) -> float:
        """Zero: N = 0."""
        return 0.0


@register_surface
class Sphere(Surface):
    """The sphere |x - c| = R, written as phi = |x - c|^2 - R^2 as in the paper, section V."""

    kind = 'sphere'
    parameters = (
        length_spec('radius', 1.0, 'sphere radius R'),
        position_spec('center', (0.0, 0.0, 0.0), 'sphere centre c'),
    )

    def __init__(self, radius: float = 1.0, center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if not radius > 0.0:
            raise InvalidParameterError('radius', radius, 'a number > 0')
        self.radius = float(radius)
        self.center = np.asarray(center, dtype=float)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'radius': self.radius, 'center': self.center.tolist()}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """|x - c|^2 - R^2."""
        d = np.asarray(x) - self.center
        return np.einsum('...i,...i->...', d, d) - self.radius ** 2

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """2 (x - c)."""
        return 2.0 * (np.asarray(x) - self.center)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """2 I."""
        return 2.0 * np.eye(3)

    def normal(self, x: np.ndarray) -> np.ndarray:
        """Return (x - c) / |x - c|."""
        d = np.asarray(x, dtype=float) - self.center
        if d.shape == (3,):
            return d / math.sqrt(float(d @ d))
        return d / np.sqrt(np.einsum('...i,...i->...', d, d))[..., None]

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return 2 (x - c) and 2 |v|^2."""
        c0, c1, c2 = self.center.tolist()
        return (2.0 * (x[0] - c0), 2.0 * (x[1] - c1), 2.0 * (x[2] - c2),
                2.0 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return 2 |v|^2 (H = 2 I), shape (...)."""
        return 2.0 * np.einsum('...i,...i->...', v, v)

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return n = (x - c)/|x - c| and N = (I - n n^T)/|x - c|."""
        d = x - self.center
        rho = math.sqrt(float(d @ d))
        n = d / rho
        return n, (np.eye(3) - np.outer(n, n)) / rho

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance ||x - c| - R|."""
        return np.abs(np.linalg.norm(np.asarray(x) - self.center, axis=-1) - self.radius)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Radial projection (undefined at the centre)."""
        d = np.asarray(x, dtype=float) - self.center
        rho = math.sqrt(float(d @ d))
        if not rho > 0.0:
            raise PlanningError('cannot project the centre of the sphere onto it')
        return self.center + d * (self.radius / rho)

    def shortest_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                          samples: int = 65) -> Geodesic:
        """
        Great-circle arc; for antipodal points, the great circle along ``heading``.

        With n0, nf the unit normals, sigma1 = unit(n0 x nf), the arc starts along
        gamma1 = sigma1 x n0, ends along gamma2 = sigma1 x nf and has length R atan2(|n0 x nf|,
        n0 . nf) (paper, section V-B, with atan2 instead of tan^-1).
        """
        n0 = _unit(x0 - self.center)
        nf = _unit(xf - self.center)
        cross = np.cross(n0, nf)
        s = float(np.linalg.norm(cross))
        theta = math.atan2(s, float(n0 @ nf))
        if s > PARALLEL_TOLERANCE:
            sigma = cross / s
        else:
            # Coincident (theta = 0) or antipodal (theta = pi): every great circle through x0
            # qualifies; take the one along the current heading.
            t = _unit(heading - (heading @ n0) * n0)
            sigma = np.cross(n0, t)
        gamma1 = np.cross(sigma, n0)
        angles = np.linspace(0.0, theta, samples)
        radial = np.cos(angles)[:, None] * n0 + np.sin(angles)[:, None] * gamma1
        tangents = -np.sin(angles)[:, None] * n0 + np.cos(angles)[:, None] * gamma1
        end_tangent = np.cross(sigma, nf) if s > PARALLEL_TOLERANCE else tangents[-1]
        return Geodesic(self.radius * theta, gamma1, end_tangent,
                        self.center + self.radius * radial, tangents)

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Rotation about sigma = n x gamma by the angle s / R."""
        d = x - self.center
        n = d / math.sqrt(float(d @ d))
        angle = s / self.radius
        c, si = math.cos(angle), math.sin(angle)
        return (self.center + self.radius * (c * n + si * gamma), c * gamma - si * n)

    def umbilic_curvature(self) -> float:
        """1 / R: N = (I - n n^T) / R."""
        return 1.0 / self.radius
