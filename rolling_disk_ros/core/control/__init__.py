"""
Carrying a plan out: tracking in feedback, command schedules and pacing, the wheel integral.

The simulator, the bridge and the planner node use these, and so do the offline loops.
"""
