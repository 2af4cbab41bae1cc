"""
Declaring and validating node parameters, including the surface every node shares.

Each parameter is declared with a ``ParameterDescriptor`` (description with its unit, range,
read-only flag) so that ``ros2 param describe`` and rqt show it. Bad values stop the node at
start-up with :class:`~rolling_disk_ros.core.base.errors.InvalidParameterError`, whose message
names the parameter, the value and what is allowed; :func:`rolling_disk_ros.ros.runner.run_node`
prints that one line and exits non-zero.

The surface parameters are ``surface.kind`` (read-only string) plus ``surface.<name>`` for each
:class:`~rolling_disk_ros.core.surfaces.ParameterSpec` of that kind (a double, a double[3] or a
string; ``surface.side``, ``outside`` or ``inside``, for every kind), the names
``rolling-disk simulate --param`` uses. New kinds registered in
:mod:`rolling_disk_ros.core.surfaces` need no change here. Overrides naming a ``surface.*``
parameter that the kind does not have (a typo) are refused; other overrides addressed to a node
that it does not declare are named in one warning (:func:`warn_undeclared`).
"""

from __future__ import annotations

from dataclasses import dataclass
import difflib
import math
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Set, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, \
    SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.base.limits import DEFAULT_COMMAND_HORIZON, DEFAULT_MAX_ACCELERATION, \
    DEFAULT_MAX_ROLL_RATE, DEFAULT_MAX_STEER_RATE, MAX_RATE
from rolling_disk_ros.core.planning.maneuver import DISK_RADIUS_RANGE
from rolling_disk_ros.core.surfaces import make_surface, Surface, surface_kinds, \
    surface_parameters
import yaml

#: Prefix of the surface parameters.
SURFACE_PREFIX = 'surface.'


@dataclass(frozen=True)
class NodeParameter:
    """
    A node parameter: name, default (its type), description, unit and allowed values.

    Attributes
    ----------
    name : str
        Parameter name.
    default : float, int, bool, str or tuple
        Default value; a tuple of n floats is a double[n] vector, a tuple of str a string[].
    description : str
        One line for ``ros2 param describe``.
    unit : str
        SI unit ('' for none).
    low, high : float, optional
        Inclusive range of a scalar number, or of each element of a vector.
    read_only : bool
        Structural parameters that cannot change while the node runs.
    nonzero : bool
        For vectors: the zero vector is refused (directions).

    """

    name: str
    default: object
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    read_only: bool = False
    nonzero: bool = False

    def allowed(self) -> str:
        """Human-readable statement of the allowed values."""
        unit = f' {self.unit}' if self.unit else ''
        if isinstance(self.default, bool):
            return 'true or false'
        if isinstance(self.default, str):
            return 'a string'
        if isinstance(self.default, tuple) and self.default and \
                isinstance(self.default[0], str):
            return 'a list of strings'
        if isinstance(self.default, tuple):
            count = {3: 'three', 6: 'six'}.get(len(self.default), str(len(self.default)))
            extra = ', not all zero' if self.nonzero else ''
            if self.low is not None and self.high is not None:
                extra += f', each in [{self.low:g}, {self.high:g}]'
            return f'{count} finite floating-point numbers{extra}{unit}'
        kind = 'an integer' if isinstance(self.default, int) else 'a floating-point number'
        if self.low is not None and self.high is not None:
            return f'{kind} in [{self.low:g}, {self.high:g}]{unit}'
        return f'{kind}{unit}'


def _override(node: Node, name: str) -> object:
    """
    Return the value given for ``name`` on the command line or in a params file, or None.

    rclpy keeps these in ``Node._parameter_overrides`` and has no public accessor for them.
    """
    parameter = node._parameter_overrides.get(name)  # noqa: SLF001 - see docstring
    return None if parameter is None else _plain(parameter.value)


def _plain(value: object) -> object:
    """Parameter values as plain Python values (arrays become lists)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)  # type: ignore[call-overload]


def _descriptor(spec: NodeParameter) -> ParameterDescriptor:
    unit = f' [{spec.unit}]' if spec.unit else ''
    descriptor = ParameterDescriptor(description=spec.description + unit,
                                     additional_constraints=spec.allowed(),
                                     read_only=spec.read_only)
    if spec.low is not None and spec.high is not None:
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(spec.low),
                                                     to_value=int(spec.high), step=1)]
        elif isinstance(spec.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return descriptor


def _default(spec: NodeParameter) -> object:
    return list(spec.default) if isinstance(spec.default, tuple) else spec.default


def _check(spec: NodeParameter, value: object) -> object:
    """Validate a declared value beyond what rclpy checks; return it as a plain value."""
    if isinstance(spec.default, float):
        if not math.isfinite(value):  # type: ignore[arg-type]
            raise InvalidParameterError(spec.name, value, spec.allowed())
        return float(value)  # type: ignore[arg-type]
    if isinstance(spec.default, tuple) and spec.default and isinstance(spec.default[0], float):
        vector = tuple(float(v) for v in value)  # type: ignore[union-attr]
        in_range = spec.low is None or spec.high is None or \
            all(spec.low <= v <= spec.high for v in vector)
        if len(vector) != len(spec.default) or not all(math.isfinite(v) for v in vector) or \
                (spec.nonzero and not any(vector)) or not in_range:
            raise InvalidParameterError(spec.name, list(vector), spec.allowed())
        return vector
    if isinstance(spec.default, tuple):
        return tuple(value)  # type: ignore[arg-type]
    return value


def declare_parameter(node: Node, spec: NodeParameter) -> object:
    """
    Declare one parameter on ``node`` and return its validated value.

    Raises
    ------
    InvalidParameterError
        Wrong type (e.g. ``1`` for a double: write ``1.0``), out of range, non-finite, a vector
        of the wrong length.

    """
    try:
        value = node.declare_parameter(spec.name, _default(spec), _descriptor(spec)).value
    except InvalidParameterTypeException:
        given = _override(node, spec.name)
        hint = ''
        if isinstance(spec.default, (float, tuple)) and not isinstance(given, str):
            hint = ' (write floating-point values with a decimal point: 1.0, not 1)'
        raise InvalidParameterError(spec.name, given, spec.allowed() + hint) from None
    except InvalidParameterValueException:
        raise InvalidParameterError(spec.name, _override(node, spec.name),
                                    spec.allowed()) from None
    return _check(spec, _plain(value))


def declare_parameters(node: Node, specs: Iterable[NodeParameter],
                       on_change: Optional[Callable[[Dict[str, object]], None]] = None
                       ) -> Dict[str, object]:
    """
    Declare several parameters; return ``{name: value}`` (see :func:`declare_parameter`).

    With ``on_change``, the parameters that are not read-only can be changed while the node runs
    (``ros2 param set``): a new value is validated as at start-up (refused with the same message
    otherwise), and once set, ``on_change`` gets the validated values of all ``specs``.
    """
    specs = tuple(specs)
    values = {spec.name: declare_parameter(node, spec) for spec in specs}
    if on_change is None:
        return values
    by_name = {spec.name: spec for spec in specs}

    def validate(parameters: List[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is not None:
                try:
                    _check(spec, _plain(parameter.value))
                except (InvalidParameterError, TypeError, ValueError) as error:
                    reason = str(error) if isinstance(error, InvalidParameterError) else \
                        str(InvalidParameterError(spec.name, _plain(parameter.value),
                                                  spec.allowed()))
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def apply(parameters: List[Parameter]) -> None:
        changed = {p.name: _check(by_name[p.name], _plain(p.value))
                   for p in parameters if p.name in by_name}
        if changed:
            values.update(changed)
            on_change(dict(values))

    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(apply)
    return values


def surface_parameter_specs(kind: str) -> Tuple[NodeParameter, ...]:
    """
    Return the node parameters ``surface.<name>`` of a surface kind (all read-only).

    A scalar spec becomes a double, a vector a double[3], a text a string.
    """
    specs = []
    for spec in surface_parameters(kind):
        if spec.is_string:
            default: object = str(spec.default)
        elif spec.is_vector:
            default = tuple(float(v) for v in spec.default)  # type: ignore[union-attr]
        else:
            default = float(spec.default)  # type: ignore[arg-type]
        description = spec.description + ('' if spec.is_string else f' ({spec.allowed})')
        specs.append(NodeParameter(SURFACE_PREFIX + spec.name, default, description,
                                   spec.unit if spec.unit != '1' else '', read_only=True))
    return tuple(specs)


def declare_surface(node: Node) -> Surface:
    """
    Declare ``surface.kind`` and that kind's ``surface.*`` parameters; build the surface.

    Raises
    ------
    InvalidParameterError
        Unknown kind, an override naming a ``surface.*`` parameter the kind does not have,
        or a value the surface refuses (for instance a non-positive sphere radius).

    """
    kinds = surface_kinds()
    kind = declare_parameter(node, NodeParameter(
        SURFACE_PREFIX + 'kind', 'plane', 'surface kind: ' + ', '.join(kinds), read_only=True))
    if kind not in kinds:
        raise InvalidParameterError(SURFACE_PREFIX + 'kind', kind, ' | '.join(kinds))
    specs = surface_parameter_specs(str(kind))
    known = {spec.name for spec in specs} | {SURFACE_PREFIX + 'kind'}
    overrides = node._parameter_overrides  # noqa: SLF001 - see _override
    unknown = sorted(name for name in overrides
                     if name.startswith(SURFACE_PREFIX) and name not in known)
    if unknown:
        raise InvalidParameterError(
            unknown[0], _override(node, unknown[0]),
            f'the parameters of surface kind {kind!r}: ' + ', '.join(sorted(known)))
    values = declare_parameters(node, specs)
    try:
        return make_surface(str(kind), {name[len(SURFACE_PREFIX):]: value
                                        for name, value in values.items()})
    except InvalidParameterError as error:
        name = SURFACE_PREFIX + error.name if SURFACE_PREFIX + error.name in known \
            else error.name
        raise InvalidParameterError(name, error.value, error.allowed) from None


#: Disk radius r, shared by every node.
DISK_RADIUS = NodeParameter('disk_radius', 0.2, 'disk (wheel) radius r', 'm', *DISK_RADIUS_RANGE,
                            read_only=True)
#: Frame of poses and of the odometry (REP 105).
ODOM_FRAME_ID = NodeParameter('odom_frame_id', 'odom', 'world-fixed frame of poses and goals',
                              read_only=True)
#: Body frame: x = heading gamma, y = n x gamma (the axle), z = surface normal n.
BASE_FRAME_ID = NodeParameter('base_frame_id', 'base_link',
                              'body frame (x forward, y along the axle, z along the normal)',
                              read_only=True)
#: Largest time a command may be stamped ahead of now: later stamps are refused, so that no
#: stamp can keep a command watchdog from firing (core/base/limits.py).
COMMAND_HORIZON = NodeParameter('command_horizon', DEFAULT_COMMAND_HORIZON,
                                'largest time a command may be stamped ahead of now (later ones '
                                'are refused; longer plans too)', 's', 1e-3, 86400.0)
#: Largest |u1|, |u2| of a command or a plan.
MAX_ACCELERATION = NodeParameter('max_acceleration', DEFAULT_MAX_ACCELERATION,
                                 'largest |u1| and |u2| of a command or a plan (beyond: '
                                 'refused)', 'rad/s^2', 1e-3, 1e6)
#: Largest |w_r| of a plan.
MAX_ROLL_RATE = NodeParameter('max_roll_rate', DEFAULT_MAX_ROLL_RATE,
                              'largest rolling rate |w_r| a plan may reach (beyond: the goal is '
                              'refused)', 'rad/s', 1e-3, MAX_RATE)
#: Largest |w_s| of a plan.
MAX_STEER_RATE = NodeParameter('max_steer_rate', DEFAULT_MAX_STEER_RATE,
                               'largest steering rate |w_s| a plan may reach (beyond: the goal '
                               'is refused)', 'rad/s', 1e-3, MAX_RATE)


def _flatten(values: object, prefix: str = '') -> List[str]:
    """Return the dotted parameter names of a ``ros__parameters`` mapping."""
    if not isinstance(values, dict):
        return [prefix[:-1]]
    names: List[str] = []
    for key, value in values.items():
        names += _flatten(value, f'{prefix}{key}.')
    return names


def addressed_parameters(argv: Sequence[str], node_name: str) -> Set[str]:
    """
    Return the parameter names a command line addresses to the node ``node_name``.

    These are the names of ``-p`` / ``--param NAME:=VALUE`` rules in ``--ros-args`` and those
    of the params-file sections naming the node (``planner``, ``/**/planner``,
    ``/robot1/planner``); a ``/**`` section is for every node (one file serves them all), so
    its names are not counted: a node does not declare most of them.
    """
    names: Set[str] = set()
    ros = False
    tokens = list(argv)
    for index, token in enumerate(tokens):
        if token == '--ros-args':
            ros = True
        elif token == '--':
            ros = False
        elif ros and index + 1 < len(tokens):
            value = tokens[index + 1]
            if token in ('-p', '--param') and ':=' in value:
                names.add(value.split(':=', 1)[0])
            elif token == '--params-file':
                names |= _file_parameters(value, node_name)
    return names


def _file_parameters(path: str, node_name: str) -> Set[str]:
    try:
        with open(path, encoding='utf-8') as stream:
            content = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError):
        return set()  # rcl reads the file itself and refuses what it cannot parse
    names: Set[str] = set()
    for key, section in (content.items() if isinstance(content, dict) else ()):
        if str(key).rstrip('/').split('/')[-1] == node_name and isinstance(section, dict):
            names |= set(_flatten(section.get('ros__parameters', {})))
    return names


def warn_undeclared(node: Node, argv: Sequence[str]) -> List[str]:
    """
    Warn once, in one line, about overrides addressed to ``node`` that it does not declare.

    Call it once the node has declared its parameters. Each unknown name comes with the
    closest declared one when there is one (``modle (did you mean model?)``).

    Returns
    -------
    list of str
        The unknown names, sorted ([] when there is nothing to warn about).

    """
    overrides = node._parameter_overrides  # noqa: SLF001 - see _override
    unknown = sorted(name for name in addressed_parameters(argv, node.get_name())
                     if name in overrides and not node.has_parameter(name))
    if unknown:
        declared = list(node.list_parameters([], 0).names)
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, declared, n=1)
            hints.append(f'{name} (did you mean {close[0]}?)' if close else name)
        node.get_logger().warning(
            f'ignoring parameter overrides that {node.get_name()} does not declare: '
            + ', '.join(hints))
    return unknown


#: Odometry covariance diagonals (REP 105): the simulator is ground truth, exact to round-off,
#: so the defaults are small but not zero (a zero variance breaks the filters that invert
#: them): 1e-9 is a standard deviation of 3.2e-5 m, rad, m/s or rad/s.
POSE_COVARIANCE = NodeParameter(
    'pose_covariance_diagonal', (1e-9,) * 6,
    'diagonal of the odometry pose covariance: x, y, z [m^2] in odom, rotations about x, y, z '
    '[rad^2]', '', 0.0, 1e6, read_only=True)
TWIST_COVARIANCE = NodeParameter(
    'twist_covariance_diagonal', (1e-9,) * 6,
    'diagonal of the odometry twist covariance, in base_link: vx, vy, vz [m^2/s^2], wx, wy, '
    'wz [rad^2/s^2]', '', 0.0, 1e6, read_only=True)
