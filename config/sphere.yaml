# The paper's sphere example (section V-C): a disk of radius 0.2 m on the sphere of radius 2 m
# centred at the origin, from the north pole heading +x to (sqrt2, -sqrt2, 0) heading
# (1, 1, 0)/sqrt2, phases of T = 2 s.
# Every node reads this file: `--ros-args --params-file config/sphere.yaml`.
/**:
  ros__parameters:
    surface:
      kind: sphere
      radius: 2.0
      center: [0.0, 0.0, 0.0]
    disk_radius: 0.2
    initial_position: [0.0, 0.0, 2.0]
    initial_heading: [1.0, 0.0, 0.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto). The
    # paper's T = 2 s maneuvers are fast (peak speed 11.2 m/s on the plane, 3.1 m/s on the
    # sphere): a 1 kg robot does them within the bridge's default limits (6 N m wheel torque,
    # 60 N magnet, mu 0.5, safety factor 1.25); a 2 kg one would saturate or slip.
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example sphere` and `rolling-disk demo`.
    example:
      goal_position: [1.4142135623730951, -1.4142135623730951, 0.0]
      goal_heading: [0.7071067811865476, 0.7071067811865476, 0.0]
# Node-specific parameters take their defaults (docs/simulator.md, docs/planner.md). They are
# deliberately not listed here in `/**/simulator` or `/**/planner` sections: rcl gives such
# sections precedence over `-p name:=value` on the command line, which would then be ignored.
