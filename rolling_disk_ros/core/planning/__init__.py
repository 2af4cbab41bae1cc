"""
The paper's three-phase rest-to-rest maneuver (section III), its paths and goal corrections.

:func:`.maneuver.plan_maneuver` plans one maneuver; :mod:`.plane_section` gives the paper's
plane-section path on other surfaces; :mod:`.corrections` plans the final corrections.
"""
