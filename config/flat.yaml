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
    # The example robot, for the command bridge (and the planner with phase_time: auto). The
    # paper's T = 2 s maneuvers are fast (peak speed 11.2 m/s on the plane, 3.1 m/s on the
    # sphere): a 1 kg robot does them within the bridge's default limits (6 N m wheel torque,
    # 60 N magnet, mu 0.5, safety factor 1.25); a 2 kg one would saturate or slip.
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example flat` and `rolling-disk demo`.
    example:
      goal_position: [5.0, 10.0, 0.0]
      goal_heading: [1.0, 0.0, 0.0]
# Node-specific parameters take their defaults (docs/simulator.md, docs/planner.md). They are
# deliberately not listed here in `/**/simulator` or `/**/planner` sections: rcl gives such
# sections precedence over `-p name:=value` on the command line, which would then be ignored.
