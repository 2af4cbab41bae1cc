# A pipe: a disk of radius 0.2 m on the cylinder x^2 + y^2 = 1 (axis z), from (1, 0, 0) heading
# along the axis to azimuth 2.5 rad, 1.5 m up, heading along the axis again. The path is the
# shorter helix (the straight line of the unrolled cylinder, closed form), phases of T = 2 s.
# Every node reads this file: `--ros-args --params-file config/cylinder.yaml`.
/**:
  ros__parameters:
    surface:
      kind: cylinder
      radius: 1.0
      center: [0.0, 0.0, 0.0]
    disk_radius: 0.2
    initial_position: [1.0, 0.0, 0.0]
    initial_heading: [0.0, 0.0, 1.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto), as
    # in config/sphere.yaml: with the bridge's default 2 kg robot the example's T = 2 s
    # maneuver keeps too little of its limits; a 1 kg one keeps a margin of 0.39 (2 kg: -0.23).
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example cylinder` and `rolling-disk demo`.
    example:
      goal_position: [-0.8011436155469337, 0.5984721441039565, 1.5]
      goal_heading: [0.0, 0.0, 1.0]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
