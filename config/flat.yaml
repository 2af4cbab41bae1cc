# The paper's flat-surface example (section IV-C): a disk of radius 0.2 m on the plane z = 0,
# from (0, 0, 0) heading +y to (5, 10, 0) heading +x, phases of T = 2 s.
# Every node reads this file: `--ros-args --params-file config/flat.yaml`.
/**:
  ros__parameters:
    surface:
      kind: plane
      point: [0.0, 0.0, 0.0]
      normal: [0.0, 0.0, 1.0]
    disk_radius: 0.2
    initial_position: [0.0, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    # The example's goal, for `rolling-disk simulate --example flat` and `rolling-disk demo`.
    example:
      goal_position: [5.0, 10.0, 0.0]
      goal_heading: [1.0, 0.0, 0.0]
# Node-specific parameters take their defaults (docs/simulator.md, docs/planner.md). They are
# deliberately not listed here in `/**/simulator` or `/**/planner` sections: rcl gives such
# sections precedence over `-p name:=value` on the command line, which would then be ignored.
