# A pipe bend: a disk of radius 0.2 m on the torus with core radius 2 m and tube radius 0.5 m
# (axis z), from the outer equator at azimuth 0 heading round the axis, to the outer equator at
# azimuth 170 degrees heading up. A long path round the torus (about 6.4 m): the numerical
# shortest geodesic, which leaves the equator over the tube (the equator is longer). T = 2 s.
# Every node reads this file: `--ros-args --params-file config/torus.yaml`.
/**:
  ros__parameters:
    surface:
      kind: torus
      major_radius: 2.0
      minor_radius: 0.5
      center: [0.0, 0.0, 0.0]
    disk_radius: 0.2
    initial_position: [2.5, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto), as
    # in config/sphere.yaml: with the bridge's default 2 kg robot the example's T = 2 s
    # maneuver keeps too little of its limits; a 1 kg one keeps a margin of 0.37 (2 kg: -0.27).
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example torus` and `rolling-disk demo`.
    example:
      goal_position: [-2.46201938253052, 0.4341204441673257, 0.0]
      goal_heading: [0.0, 0.0, 1.0]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
