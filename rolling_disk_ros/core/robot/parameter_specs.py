"""
The robot parameters by name: what each one is, its default and range, and the robot they build.

These are the names, defaults and ranges of the command bridge's node parameters (the planner
with ``phase_time: auto`` and the dynamic simulator declare them too; :mod:`rolling_disk_ros.ros`
only declares them, docs/command_bridge.md lists them), and the offline tools
(``rolling-disk simulate``, ``plan``, ``reach``, the scenarios) build the same robot from a
parameter file without ROS. ``disk_radius`` is not among them: every node declares it itself,
and it is passed alongside.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Sequence, Tuple, Union

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.robot.parameters import MagnetModel, RobotParameters

#: A value: a number, or a 3-vector (gravity).
SpecValue = Union[float, Tuple[float, float, float]]


@dataclass(frozen=True)
class RobotParameterSpec:
    """
    One robot parameter: name, default, description, unit and allowed range.

    Attributes
    ----------
    name : str
        The parameter name (a :class:`~rolling_disk_ros.core.robot.parameters.RobotParameters`
        field, or one that builds its magnet).
    default : float or tuple of 3 floats
        Default value (its type is the parameter's: a double or a double[3]).
    description : str
        One line for ``ros2 param describe``, without the unit.
    unit : str
        SI unit ('' for none).
    low, high : float, optional
        Inclusive range of a number (None: only what :class:`RobotParameters` checks).

    """

    name: str
    default: SpecValue
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None


#: The robot parameters, in the order the nodes declare them.
ROBOT_PARAMETER_SPECS = (
    RobotParameterSpec('mass', 2.0, 'robot mass m', 'kg', 1e-3, 1e4),
    RobotParameterSpec('wheel_inertia', 0.0,
                       'wheel inertia I_a about its axle (0.0: solid disk m r^2 / 2)', 'kg m^2',
                       0.0, 1e3),
    RobotParameterSpec('steer_inertia', 0.0,
                       'inertia I_s about the surface normal (0.0: solid disk m r^2 / 4)',
                       'kg m^2', 0.0, 1e3),
    RobotParameterSpec('friction_coefficient', 0.5,
                       'static friction coefficient mu of the tread', '', 1e-3, 10.0),
    RobotParameterSpec('kinetic_friction_coefficient', 0.0,
                       'kinetic friction coefficient mu_k while slipping, at most the static one '
                       '(0.0: equal to friction_coefficient)', '', 0.0, 10.0),
    RobotParameterSpec('rolling_resistance_arm', 0.002,
                       'rolling-resistance lever arm f of the contact force', 'm', 0.0, 1.0),
    RobotParameterSpec('contact_patch_radius', 0.005,
                       'contact patch radius for the pivot-scrub torque (2/3) mu F_c a', 'm',
                       0.0, 1.0),
    RobotParameterSpec('friction_smoothing_rate', 0.01,
                       'rate w_e of the smooth sign tanh(w / w_e) of both resistances', 'rad/s',
                       1e-6, 1e3),
    RobotParameterSpec('friction_compensation', 1.0,
                       "share of the rolling resistance and pivot scrub the bridge's torque law "
                       'compensates (1.0: all; below 1 the law stays dissipative while the real '
                       'contact force is at least this share of the believed one)', '', 0.0,
                       1.0),
    RobotParameterSpec('gravity', (0.0, 0.0, -9.81), 'gravity vector in the odom frame',
                       'm/s^2'),
    RobotParameterSpec('max_wheel_torque', 6.0, 'wheel torque limit', 'N m', 1e-6, 1e4),
    RobotParameterSpec('max_steer_torque', 2.0, 'steering torque limit', 'N m', 1e-6, 1e4),
    RobotParameterSpec('max_magnet_force', 60.0, 'largest magnet pull', 'N', 1e-6, 1e6),
    RobotParameterSpec('magnet_gain', 20.0,
                       'magnet model F = F_sat tanh(k I^2 / F_sat): gain k', 'N/A^2', 1e-9, 1e9),
    RobotParameterSpec('magnet_saturation_force', 100.0,
                       'magnet model: saturation force F_sat (> max_magnet_force)', 'N', 1e-6,
                       1e7),
    RobotParameterSpec('safety_factor', 1.25, 'safety factor SF on the required magnet force',
                       '', 1.0, 100.0),
)


def robot_defaults() -> Dict[str, object]:
    """Return ``{name: default}`` of every robot parameter."""
    return {spec.name: spec.default for spec in ROBOT_PARAMETER_SPECS}


def robot_parameters(values: Mapping[str, object], disk_radius: float) -> RobotParameters:
    """
    Build the robot from a value for every robot parameter (as the nodes declared them).

    A zero ``wheel_inertia``, ``steer_inertia`` or ``kinetic_friction_coefficient`` means the
    field's default (the solid disk, mu_k = mu). Raises InvalidParameterError naming the field.
    """
    p = values
    return RobotParameters(
        mass=p['mass'], disk_radius=disk_radius,
        friction_coefficient=p['friction_coefficient'], gravity=p['gravity'],
        max_wheel_torque=p['max_wheel_torque'], max_steer_torque=p['max_steer_torque'],
        max_magnet_force=p['max_magnet_force'],
        magnet=MagnetModel(p['magnet_gain'], p['magnet_saturation_force']),
        safety_factor=p['safety_factor'], wheel_inertia=p['wheel_inertia'] or None,
        steer_inertia=p['steer_inertia'] or None,
        rolling_resistance_arm=p['rolling_resistance_arm'],
        contact_patch_radius=p['contact_patch_radius'],
        friction_smoothing_rate=p['friction_smoothing_rate'],
        kinetic_friction_coefficient=p['kinetic_friction_coefficient'] or None,
        friction_compensation=p['friction_compensation'])


def robot_from_values(values: Mapping[str, object], disk_radius: float,
                      overrides: Sequence[Tuple[str, object]] = (),
                      what: str = 'robot parameter') -> RobotParameters:
    """
    Build the robot from the defaults, the robot parameters among ``values``, then ``overrides``.

    Parameters
    ----------
    values : mapping
        Parameters by name (a parameter file's, say); names that are not robot parameters are
        left out.
    disk_radius : float
        r [m].
    overrides : sequence of (str, value)
        Applied last, in order; a list value is taken as a vector.
    what : str
        Names the source of ``overrides`` in the error for a name that is not a robot parameter.

    Raises
    ------
    InvalidParameterError
        An override naming no robot parameter, or a value the robot refuses.

    """
    merged = robot_defaults()
    merged.update({k: v for k, v in values.items() if k in merged})
    for name, value in overrides:
        if name not in merged:
            raise InvalidParameterError(what, name, ', '.join(sorted(merged)))
        merged[name] = tuple(value) if isinstance(value, list) else value
    return robot_parameters(merged, disk_radius)
