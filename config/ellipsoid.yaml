# A tank head: a disk of radius 0.2 m on the ellipsoid with semi-axes (2, 1.5, 1) m, from
# (2, 0, 0) heading +y to the point at longitude 2.2 rad, latitude 0.6 rad heading "up" (the
# tangent direction nearest +z). Numerical shortest geodesic, T = 2 s.
# Every node reads this file: `--ros-args --params-file config/ellipsoid.yaml`.
/**:
  ros__parameters:
    surface:
      kind: ellipsoid
      semi_axes: [2.0, 1.5, 1.0]
      center: [0.0, 0.0, 0.0]
    disk_radius: 0.2
    initial_position: [2.0, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto), as
    # in config/sphere.yaml: with the bridge's default 2 kg robot the example's T = 2 s
    # maneuver keeps too little of its limits; a 1 kg one keeps a margin of 0.46 (2 kg: -0.08).
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example ellipsoid` and `rolling-disk demo`.
    example:
      goal_position: [-0.9714218629699471, 1.0009213148980576, 0.5646424733950354]
      goal_heading: [0.35658686249849036, -0.6531830045883599, 0.6679803679827764]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
