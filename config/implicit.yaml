# A user's own surface: phi(x, y, z) = x**2 + y**2/4 + z**2 - 1 (an ellipsoid with semi-axes
# 1, 2, 1 m), parsed safely and differentiated symbolically. A disk of radius 0.2 m from
# (1, 0, 0) heading +y to the point at longitude 2 rad, latitude 0.5 rad heading "up" (the
# tangent direction nearest +z).
# Numerical shortest geodesic, T = 2 s. The expression may use numbers, x, y, z, + - * / ** ( ),
# pi, E, sin, cos, tan, asin, acos, atan, sinh, cosh, tanh, exp, log, sqrt, Abs.
# Every node reads this file: `--ros-args --params-file config/implicit.yaml`.
/**:
  ros__parameters:
    surface:
      kind: implicit
      phi: 'x**2 + y**2/4 + z**2 - 1'
    disk_radius: 0.2
    initial_position: [1.0, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto), as
    # in config/sphere.yaml: with the bridge's default 2 kg robot the example's T = 2 s
    # maneuver keeps too little of its limits; a 1 kg one keeps a margin of 0.52 (2 kg: 0.05).
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example implicit` and `rolling-disk demo`.
    example:
      goal_position: [-0.36520320693961544, 1.595967130708011, 0.479425538604203]
      goal_heading: [0.4478514159684053, -0.4892865983545409, 0.7483500076072268]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
