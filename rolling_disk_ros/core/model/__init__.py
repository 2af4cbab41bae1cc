"""
The kinematic model (4)-(7): state, frames, the exact integrator, braking, timed commands.

The disk rolls without slipping; :mod:`rolling_disk_ros.core.robot.contact_dynamics` drops that
assumption for the robot's dynamic model.
"""
