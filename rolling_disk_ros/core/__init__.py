"""
ROS-free numerical core: surfaces, geodesics, dynamics (4)-(7), planning, actuation, control.

Nothing in this package imports rclpy or any ROS message package; a test proves it. Inputs and
outputs are numpy arrays and small frozen dataclasses. The subpackages, each importing only
those before it (a test asserts the order):

``base``
    errors, units, domain and motion limits, the bang-bang profile (9);
``surfaces``
    the surface base class and kinds, the geodesic arc type, display meshes;
``geodesics``
    the shortest-geodesic solver (closed form where a surface has one, else fan and shooting);
``model``
    the kinematic model (4)-(7), frames, the exact integrator, braking, the command timeline;
``robot``
    robot parameters, the torque law and adhesion, the dynamic (stick, slip) model, noise;
``planning``
    the paper's three-phase maneuver, plane sections, goal errors and final corrections;
``feasibility``
    the shortest feasible phase time, reachability maps, goal grids;
``control``
    tracking, the command schedules and pacing, the wheel integral, the goal life;
``offline``
    the closed loops run without ROS (kinematic, with the bridge, as the live graph).
"""
