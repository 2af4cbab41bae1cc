# A magnetic climber on a vertical steel wall: the plane x = 0 (the robot on its +x side),
# gravity (0, 0, -9.81) in the wall's plane. A 2 kg robot with 50 mm wheels climbs 1 m while
# moving 1 m sideways: it turns 45 degrees from straight up, rolls, and turns 45 degrees more
# to face along the wall (phases of T = 3 s).
# Every node reads this file: `--ros-args --params-file config/wall.yaml`.
# The dynamic simulator (`model: dynamic`) takes the robot parameters below as the bridge does;
# `plant.<name>` overrides one for the simulated robot only (the robot as it really is), e.g. a
# magnet 30 % weaker than the bridge believes:
#   plant.magnet_gain: 14.0  plant.magnet_saturation_force: 70.0
# For a robot known only roughly, the command bridge has friction_compensation (default 1.0:
# compensate all of the resistances; 0.95 stays dissipative with a magnet up to 5 % weaker than
# believed) and wheel_integral_gain (default 0.0; 0.5 holds and drives a robot heavier than
# believed): the wall scenarios of a wrong model set them on the command line
# (rolling_disk_ros/scenarios.py, docs/command_bridge.md "A law for a wrong model").
/**:
  ros__parameters:
    surface:
      kind: plane
      point: [0.0, 0.0, 0.0]
      normal: [1.0, 0.0, 0.0]
    disk_radius: 0.05
    initial_position: [0.0, 0.0, 0.5]
    initial_heading: [0.0, 0.0, 1.0]
    phase_time: 3.0
    # The robot (command bridge, planner with phase_time: auto, dynamic simulator). On the wall
    # at rest the bridge holds with SF m |g| / mu = 49 N of its 60 N; the climb needs 51 N.
    mass: 2.0
    gravity: [0.0, 0.0, -9.81]
    friction_coefficient: 0.5
    max_magnet_force: 60.0
    magnet_gain: 20.0
    magnet_saturation_force: 100.0
    # The example's goal, for `rolling-disk simulate --example wall` and `rolling-disk demo`.
    example:
      goal_position: [0.0, 1.0, 1.5]
      goal_heading: [0.0, 1.0, 0.0]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
