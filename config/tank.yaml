# Inside a vertical cylindrical steel tank of radius 2 m (axis z): the robot touches the wall
# from the inside (`surface.side: inside`, the body normal points to the axis). A 2 kg robot
# with 50 mm wheels climbs 1 m along a helix to azimuth 0.5 rad, heading up again (phases of
# T = 3 s). Gravity (0, 0, -9.81) lies in the wall's tangent planes.
# Every node reads this file: `--ros-args --params-file config/tank.yaml`.
/**:
  ros__parameters:
    surface:
      kind: cylinder
      radius: 2.0
      center: [0.0, 0.0, 0.0]
      side: inside
    disk_radius: 0.05
    initial_position: [2.0, 0.0, 0.5]
    initial_heading: [0.0, 0.0, 1.0]
    phase_time: 3.0
    # The robot (command bridge, planner with phase_time: auto, dynamic simulator): held at
    # rest with SF m |g| / mu = 49 N of its 60 N magnet.
    mass: 2.0
    gravity: [0.0, 0.0, -9.81]
    friction_coefficient: 0.5
    max_magnet_force: 60.0
    # The example's goal, for `rolling-disk simulate --example tank` and `rolling-disk demo`.
    example:
      goal_position: [1.7551651237807455, 0.958851077208406, 1.5]
      goal_heading: [0.0, 0.0, 1.0]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
