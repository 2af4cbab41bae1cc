"""
Which plans a robot can carry out: the shortest feasible phase time, reachability maps.

A plan is feasible when it keeps a margin on every limit of the robot (torques, adhesion) and
stays within the planner's motion limits.
"""
