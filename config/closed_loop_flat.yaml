# Closed-loop scenario on the plane (issue 10): a 2 kg climber robot of radius 5 cm rolls
# 1.1 m, from (0, 0, 0) heading +y to (1, 0.5, 0) heading +x, phases of T = 3 s.
# The bridge believes `mass`; the dynamic simulator's robot can differ (`plant.mass:=2.5`),
# be pushed (`disturbance`) or be measured with noise (`odom_position_noise`, ...):
#   rolling-disk demo --example closed_loop_flat --model dynamic --control feedback
/**:
  ros__parameters:
    surface:
      kind: plane
      point: [0.0, 0.0, 0.0]
      normal: [0.0, 0.0, 1.0]
    disk_radius: 0.05
    initial_position: [0.0, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 3.0
    mass: 2.0
    example:
      goal_position: [1.0, 0.5, 0.0]
      goal_heading: [1.0, 0.0, 0.0]
