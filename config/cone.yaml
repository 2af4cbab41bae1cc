# A hopper: a disk of radius 0.2 m on the cone of half-angle pi/6 with its apex at the origin
# (axis z, upper nappe), from 2 m up heading round the axis to azimuth 2.5 rad, 1 m up, heading
# up the slope. The path is a straight line of the unrolled cone (closed form) that keeps clear
# of the apex, which is rejected. T = 2 s.
# Every node reads this file: `--ros-args --params-file config/cone.yaml`.
/**:
  ros__parameters:
    surface:
      kind: cone
      half_angle: 0.5235987755982988
      center: [0.0, 0.0, 0.0]
    disk_radius: 0.2
    initial_position: [1.1547005383792515, 0.0, 2.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto), as
    # in config/sphere.yaml: with the bridge's default 2 kg robot the example's T = 2 s
    # maneuver keeps too little of its limits; a 1 kg one keeps a margin of 0.40 (2 kg: -0.19).
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example cone` and `rolling-disk demo`.
    example:
      goal_position: [-0.4625404820955722, 0.3455280535009118, 1.0]
      goal_heading: [-0.4005718077734668, 0.2992360720519782, 0.8660254037844387]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
