"""
The robot: its parameters, the torque and magnet law, the dynamic contact model, sensor noise.

The torque law (:mod:`.actuation`) maps (u1, u2) to wheel and steering torques and a magnet
force; the dynamic model (:mod:`.contact_dynamics`) is its exact inverse while the disk sticks.
"""
