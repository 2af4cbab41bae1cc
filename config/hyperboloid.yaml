# A cooling tower: a disk of radius 0.2 m on the hyperboloid of one sheet x^2 + y^2 - z^2 = 1,
# from the waist point (1, 0, 0) heading +y to (cosh 0.5 cos 1, cosh 0.5 sin 1, sinh 0.5)
# heading "up" (the tangent direction nearest +z): the reference notes' case (section 2.4),
# geodesic 1.172496 m long, against 1.178067 m for the paper's plane section. Numerical
# shortest geodesic, T = 2 s.
# Every node reads this file: `--ros-args --params-file config/hyperboloid.yaml`.
/**:
  ros__parameters:
    surface:
      kind: hyperboloid
      semi_axes: [1.0, 1.0, 1.0]
      center: [0.0, 0.0, 0.0]
    disk_radius: 0.2
    initial_position: [1.0, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    # The example robot, for the command bridge (and the planner with phase_time: auto), as
    # in config/sphere.yaml: with the bridge's default 2 kg robot the example's T = 2 s
    # maneuver keeps too little of its limits; a 1 kg one keeps a margin of 0.51 (2 kg: 0.03).
    mass: 1.0
    # The example's goal, for `rolling-disk simulate --example hyperboloid` and the demo.
    example:
      goal_position: [0.6092589091577942, 0.948864531437168, 0.5210953054937474]
      goal_heading: [0.226652060262561, 0.3529896694618609, 0.9077594047058629]
# Node-specific parameters take their defaults (see config/flat.yaml for why they are not here).
