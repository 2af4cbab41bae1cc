"""
The robot: its parameters, the torque and magnet law, the dynamic contact model, sensor noise.

The torque law (:mod:`.torque_law`, the resistances' smooth sign in :mod:`.smooth_sign`) maps
(u1, u2) to wheel and steering torques and a magnet force, and the bridge's output for one state
(:mod:`.actuation`) applies it, scaled and clamped; the dynamic model (:mod:`.contact_dynamics`,
its equations in :mod:`.contact_equations`) is its exact inverse while the disk sticks. The
parameters by name, with their defaults, are :mod:`.parameter_specs`.
"""
