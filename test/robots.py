"""
The robots of the tests, as RobotParameters: the command bridge's and a strong one.

``bridge_robot`` has the command bridge's default limits, magnet and resistances
(rolling_disk_ros/core/robot/parameter_specs.py holds them), and by default config/flat.yaml's 1 kg
robot on the paper's r = 0.2 m disk. ``strong_robot`` is a 2 kg, r = 5 cm robot whose limits a
test's maneuver does not reach. Every other field takes RobotParameters' default; ``changes``
replace any field.
"""

from rolling_disk_ros.core.robot.parameters import MagnetModel, RobotParameters

#: Gravity on a floor [m/s^2].
FLOOR = (0.0, 0.0, -9.81)
#: Fields that take both resistances away (rolling resistance and pivot scrub).
NO_RESISTANCES = {'rolling_resistance_arm': 0.0, 'contact_patch_radius': 0.0}


def bridge_robot(mass=1.0, disk_radius=0.2, gravity=FLOOR, **changes):
    """
    Return a robot of ``mass`` [kg] and ``disk_radius`` [m] with the bridge's defaults.

    mu 0.5, 6 N m of wheel and 2 N m of steering torque, a 60 N magnet with gain 20 N/A^2
    saturating at 100 N, safety factor 1.25, a 2 mm rolling-resistance arm and a 5 mm contact
    patch, in ``gravity`` [m/s^2].
    """
    values = {'mass': mass, 'disk_radius': disk_radius, 'friction_coefficient': 0.5,
              'gravity': gravity, 'max_wheel_torque': 6.0, 'max_steer_torque': 2.0,
              'max_magnet_force': 60.0, 'magnet': MagnetModel(20.0, 100.0),
              'rolling_resistance_arm': 0.002, 'contact_patch_radius': 0.005}
    values.update(changes)
    return RobotParameters(**values)


def strong_robot(gravity=FLOOR, **changes):
    """
    Return a 2 kg, r = 5 cm robot with mu 0.5 and limits beyond a test maneuver's needs.

    50 N m of wheel and 20 N m of steering torque, a 300 N magnet with gain 20 N/A^2 saturating
    at 400 N, safety factor 1.25, no resistances, in ``gravity`` [m/s^2].
    """
    values = {'mass': 2.0, 'disk_radius': 0.05, 'friction_coefficient': 0.5, 'gravity': gravity,
              'max_wheel_torque': 50.0, 'max_steer_torque': 20.0, 'max_magnet_force': 300.0,
              'magnet': MagnetModel(gain=20.0, saturation_force=400.0)}
    values.update(changes)
    return RobotParameters(**values)
