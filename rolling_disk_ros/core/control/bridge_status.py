"""
The command bridge's status: every condition in force, the worst first, as one report.

At every output the command bridge reports what it is doing and why on ``/diagnostics``
(docs/command_md): an e-stop, lost odometry, a command the magnet cannot hold, a
saturated torque, the lifecycle state, and the idle or watchdog brake-and-hold.
:func:`bridge_status` gathers the conditions of one output; the bridge publishes them and logs
every change.
"""

from __future__ import annotations

from typing import Tuple

from rolling_disk_ros.core.robot.actuation import Actuation
from rolling_disk_ros.core.robot.parameters import RobotParameters

#: The levels, as diagnostic_msgs/DiagnosticStatus numbers them.
OK, WARN, ERROR, STALE = 0, 1, 2, 3


def bridge_status(robot: RobotParameters, out: Actuation, *, e_stop: bool, active: bool,
                  running: bool, have_state: bool, state_seen: bool, commanded: bool,
                  state_timeout: float, cmd_timeout: float) -> Tuple[int, Tuple[str, ...], str]:
    """
    Return the level, the condition tags and the message: every active condition, worst first.

    The level is the worst condition's; with none, (OK, ('ok',), 'ok').

    Parameters
    ----------
    robot : RobotParameters
        The robot the bridge believes in (its limits).
    out : Actuation
        What the bridge outputs now.
    e_stop : bool
        The e-stop is engaged.
    active : bool
        The lifecycle state is active.
    running : bool
        Carrying out commands (active, no e-stop, a command fresh).
    have_state : bool
        The odometry is fresh.
    state_seen : bool
        Odometry arrived at least once.
    commanded : bool
        A command was taken since the bridge was configured, or since a deactivation or an
        e-stop dropped the queue (False: idle rather than the watchdog).
    state_timeout, cmd_timeout : float
        ``state_timeout`` and ``cmd_timeout`` [s].

    """
    found = []
    if e_stop:
        found.append((ERROR, 'e_stop', 'e-stop engaged: zero torque, magnet holding'))
    if not have_state:
        lost = 'no odometry yet' if not state_seen else \
            f'no odometry for more than {state_timeout:g} s'
        found.append((STALE, 'state',
                      f'{lost}: zero torque, magnet at the worst-case holding force '
                      f'{out.required_magnet_force:.4g} N'))
    if out.magnet_need > robot.max_magnet_force:
        # The full need: the command in force, those within magnet_lookahead, holding.
        scaled = f'accelerations scaled by {out.acceleration_scale:.3g}' \
            if out.adhesion_limited else \
            f'the command in force needs {max(out.required_magnet_force, 0.0):.1f} N'
        found.append((ERROR, 'adhesion',
                      f'infeasible: {out.magnet_need:.4g} N of magnet force needed (with '
                      f'the holding force and the commands due within magnet_lookahead), '
                      f'max_magnet_force is {robot.max_magnet_force:.4g} N; {scaled}'))
    if out.torque_saturated:
        found.append((WARN, 'torque',
                      f'torque saturated: demand {out.wheel_torque_demand:.4g} / '
                      f'{out.steer_torque_demand:.4g} N m, limits '
                      f'{robot.max_wheel_torque:.4g} / {robot.max_steer_torque:.4g}'))
    if not active:
        found.append((WARN, 'inactive', 'inactive (lifecycle): braking to rest and holding, '
                      'magnet holding, commands refused'))
    elif not running and not e_stop:
        if not commanded:
            found.append((OK, 'idle', 'idle: no command yet, braking to rest and holding, '
                          'magnet holding'))
        else:
            found.append((WARN, 'watchdog',
                          f'watchdog: no command for more than {cmd_timeout:g} s, '
                          'braking to rest and holding, magnet holding'))
    if not found:
        return OK, ('ok',), 'ok'
    found.sort(key=lambda f: -f[0])
    return found[0][0], tuple(f[1] for f in found), '; '.join(f[2] for f in found)
