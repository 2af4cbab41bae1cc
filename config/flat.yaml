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
# Node-specific defaults (the values the nodes also use without this file; docs/simulator.md
# and docs/planner.md explain each). `/**/name` matches the node in any namespace.
/**/simulator:
  ros__parameters:
    update_rate: 1000.0
    publish_rate: 100.0
    cmd_timeout: 0.5
    brake_deceleration: 20.0
    publish_clock: false
    real_time_factor: 1.0
/**/planner:
  ros__parameters:
    goal_position_tolerance: 0.001
    goal_heading_tolerance: 0.001745
    rest_rate_tolerance: 1.0e-06
    surface_tolerance: 0.01
    odom_timeout: 1.0
    settle_time: 0.1
    command_lead_time: 0.3
    brake_deceleration: 20.0
