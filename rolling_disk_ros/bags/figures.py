"""
Figures of a recorded run, after the paper's Figs. 4-6 and 8-10, as PNG files.

- ``position.png``: contact point x(t) [m] (Figs. 4 and 8);
- ``frame.png``: heading gamma(t) and axle sigma(t) (Figs. 5 and 9);
- ``inputs_rates.png``: inputs u1, u2 [rad/s^2] and rates w_r, w_s [rad/s] (Figs. 6 and 10);
- ``path3d.png``: the contact path in 3-D on the surface, with the plan and the goal;
- ``torques.png`` and ``adhesion.png`` where the bag has torques, magnet or margin data;
- ``contact.png`` where it has the dynamic simulator's contact status: mode, slip speed, and
  traction against the friction limit mu_s F_c.

:func:`plot_closed_loop` compares the control modes on one scenario (runs of
:mod:`rolling_disk_ros.core.offline.graph_loop`): paths against the plan and tracking errors over
time; :func:`plot_comparison` the same from bags (:mod:`rolling_disk_ros.bags.plan_tracking`),
the push shaded and the final errors in the legend.

matplotlib runs with the Agg backend: no display is needed.
"""

from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')

from matplotlib.figure import Figure  # noqa: E402, I100, I202 - the backend must be chosen first
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rolling_disk_ros.bags.analysis import RunData  # noqa: E402
from rolling_disk_ros.bags.contact import MODES  # noqa: E402
from rolling_disk_ros.bags.plan_tracking import PlanTracking, push_spans  # noqa: E402
from rolling_disk_ros.core.surfaces import Surface  # noqa: E402

#: Figure resolution [dots per inch].
DPI = 110
#: Points per axis of the surface mesh drawn under the path.
MESH_POINTS = 40
#: Time shown before the first command [s].
PRE_ROLL = 0.5
#: Extra room around the path when drawing a plane [fraction of the path's extent].
PLANE_MARGIN = 0.15
COMPONENTS = ('1', '2', '3')
#: Axis labels of the adhesion figure by unit.
ADHESION_LABELS = {'N': 'magnet force [N]', 'A': 'coil current [A]',
                   '1': 'adhesion margin [1]', '': 'value'}


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _time_axis(ax, run: RunData) -> None:
    """Label the time axis; show the maneuver, not the rest long before it."""
    left = run.odom_times[0]
    if run.inputs is not None:
        left = max(left, -PRE_ROLL)
    if run.odom_times[-1] > left:
        ax.set_xlim(left, run.odom_times[-1])
    ax.set_xlabel('time t [s]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')


def plot_position(run: RunData, path: Path) -> Path:
    """Plot contact point components x1, x2, x3 [m] against time (paper Figs. 4 and 8)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, label in enumerate(COMPONENTS):
        ax.plot(run.odom_times, run.positions[:, i], label=f'$x_{label}$')
    if run.goal is not None:
        for i in range(3):
            ax.axhline(run.goal[0][i], color=f'C{i}', linestyle=':', linewidth=0.8)
    ax.set_ylabel('position [m]')
    ax.set_title('Contact point x(t) (dotted: goal)')
    _time_axis(ax, run)
    return _save(fig, path)


def plot_frame(run: RunData, path: Path) -> Path:
    """Plot heading gamma(t) and axle sigma(t) = n x gamma components (paper Figs. 5 and 9)."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for i, label in enumerate(COMPONENTS):
        top.plot(run.odom_times, run.headings[:, i], label=rf'$\gamma_{label}$')
        bottom.plot(run.odom_times, run.sigmas[:, i], label=rf'$\sigma_{label}$')
    top.set_ylabel(r'heading $\gamma$ [1]')
    top.set_title(r'Body frame: heading $\gamma(t)$ and axle $\sigma(t) = n \times \gamma$')
    top.grid(True, alpha=0.3)
    top.legend(loc='best', fontsize='small')
    bottom.set_ylabel(r'axle $\sigma$ [1]')
    _time_axis(bottom, run)
    return _save(fig, path)


def plot_inputs_rates(run: RunData, path: Path) -> Path:
    """Plot inputs u1, u2 (steps from each command's stamp) and rates w_r, w_s (Figs. 6 and 10)."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    if run.inputs is not None:
        times = np.append(run.inputs.times, max(run.inputs.times[-1], run.odom_times[-1]))
        for i, label in enumerate(('$u_1$ (rolling)', '$u_2$ (steering)')):
            values = np.append(run.inputs.values[:, i], run.inputs.values[-1, i])
            top.step(times, values, where='post', label=label)
    else:
        top.text(0.5, 0.5, 'no cmd_accel in the bag', ha='center', transform=top.transAxes)
    top.set_ylabel(r'acceleration [rad/s$^2$]')
    top.set_title('Inputs and rates')
    top.grid(True, alpha=0.3)
    if run.inputs is not None:
        top.legend(loc='best', fontsize='small')
    if run.rolling_rate is not None:
        bottom.plot(run.rolling_rate.times, run.rolling_rate.values, label=r'$\omega_r$')
    elif run.disk_radius:
        bottom.plot(run.odom_times, run.speeds / run.disk_radius, label=r'$\omega_r$')
    else:
        bottom.plot(run.odom_times, run.speeds, label=r'$r\,\omega_r$ [m/s]')
    if run.steering_rate is not None:
        bottom.plot(run.steering_rate.times, run.steering_rate.values, label=r'$\omega_s$')
    else:
        bottom.plot(run.odom_times, run.steering_rates, label=r'$\omega_s$')
    bottom.set_ylabel('rate [rad/s]')
    _time_axis(bottom, run)
    return _save(fig, path)


def _draw_surface(ax, surface: Surface, points: np.ndarray) -> None:
    description = surface.describe()
    if description['kind'] == 'sphere':
        radius = float(description['radius'])
        center = np.asarray(description['center'], dtype=float)
        u, v = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, MESH_POINTS),
                           np.linspace(0.0, np.pi, MESH_POINTS // 2))
        ax.plot_wireframe(center[0] + radius * np.cos(u) * np.sin(v),
                          center[1] + radius * np.sin(u) * np.sin(v),
                          center[2] + radius * np.cos(v), color='0.6', linewidth=0.3)
    elif description['kind'] == 'plane':
        normal = np.asarray(description['normal'], dtype=float)
        base = surface.project(points.mean(axis=0))
        helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
        e1 = np.cross(normal, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(normal, e1)
        extent = max(float(np.ptp(points, axis=0).max()), 1.0) * (0.5 + PLANE_MARGIN)
        a, b = np.meshgrid(np.linspace(-extent, extent, 2), np.linspace(-extent, extent, 2))
        grid = base + a[..., None] * e1 + b[..., None] * e2
        ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2], color='0.8', alpha=0.3)


def plot_path3d(run: RunData, path: Path) -> Path:
    """Plot the contact path in 3-D on the surface, the planned path and the goal."""
    fig = plt.figure(figsize=(6.5, 6))
    ax = fig.add_subplot(projection='3d')
    points = run.positions
    if run.surface is not None:
        _draw_surface(ax, run.surface, points)
    ax.plot(points[:, 0], points[:, 1], points[:, 2], color='C0', linewidth=2,
            label='contact path (odom)')
    if len(run.plan_points):
        ax.plot(run.plan_points[:, 0], run.plan_points[:, 1], run.plan_points[:, 2],
                color='C1', linestyle='--', label='plan')
    ax.scatter(*points[0], color='C2', s=30, label='start')
    if run.goal is not None:
        ax.scatter(*run.goal[0], color='C3', marker='x', s=50, label='goal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.set_title('Contact path on the surface')
    ax.legend(loc='upper left', fontsize='small')
    if run.surface is not None and run.surface.describe()['kind'] == 'sphere':
        ax.set_box_aspect((1.0, 1.0, 1.0))
    return _save(fig, path)


def plot_torques(run: RunData, path: Path) -> Path:
    """Plot wheel and steering torques [N m] against time."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(run.torque_names):
        ax.plot(run.torques.times, run.torques.values[:, i], label=name)
    ax.set_ylabel('torque [N m]')
    ax.set_title('Joint torques (effort_controller/commands)')
    _time_axis(ax, run)
    return _save(fig, path)


def plot_adhesion(run: RunData, path: Path) -> Path:
    """Plot magnet force, coil current and adhesion margin against time, one axis per unit."""
    groups: Dict[str, Dict[str, object]] = {}
    for label, series in {**run.magnet, **run.margins}.items():
        groups.setdefault(series.unit, {})[label] = series
    fig, axes = plt.subplots(len(groups), 1, figsize=(7, 3.2 * len(groups)), sharex=True,
                             squeeze=False)
    for ax, (unit, group) in zip(axes[:, 0], sorted(groups.items())):
        for label, series in group.items():
            ax.plot(series.times, series.values, label=label)
        ax.set_ylabel(ADHESION_LABELS.get(unit, f'value [{unit}]'))
        _time_axis(ax, run)
    axes[0, 0].set_title('Magnet and adhesion (margin: unused fraction of the tightest limit)')
    return _save(fig, path)


def plot_contact(run: RunData, path: Path) -> Path:
    """Plot contact mode, slip speed [m/s] and traction against mu_s F_c [N] over time."""
    contact = run.contact
    fig, (mode_ax, slip_ax, force_ax) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    mode_ax.step(contact.times, contact.modes, where='post', label='contact mode')
    mode_ax.set_yticks(range(len(MODES)), MODES)
    mode_ax.set_title('Contact (simulator, model dynamic)')
    slip_ax.plot(contact.times, contact.values['slip_speed'], label='slip speed |v_s|')
    slip_ax.set_ylabel('slip speed [m/s]')
    force_ax.plot(contact.times, contact.values['traction'], label='traction |f|')
    force_ax.plot(contact.times, contact.values['friction_limit'], '--',
                  label='friction limit mu_s F_c')
    force_ax.plot(contact.times, contact.values['normal_force'], ':', label='normal force F_c')
    force_ax.set_ylabel('force [N]')
    for ax in (mode_ax, slip_ax, force_ax):
        _time_axis(ax, run)
    return _save(fig, path)


def write_figures(run: RunData, directory: Path) -> List[Path]:
    """Write every figure the run has data for into ``directory``; return their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    written = [plot_position(run, directory / 'position.png'),
               plot_frame(run, directory / 'frame.png'),
               plot_inputs_rates(run, directory / 'inputs_rates.png'),
               plot_path3d(run, directory / 'path3d.png')]
    if run.torques is not None:
        written.append(plot_torques(run, directory / 'torques.png'))
    if run.magnet or run.margins:
        written.append(plot_adhesion(run, directory / 'adhesion.png'))
    if run.contact is not None:
        written.append(plot_contact(run, directory / 'contact.png'))
    return written


def _path_axes(points: np.ndarray) -> Tuple[int, int]:
    """Return the two odom axes a path is drawn on: all but the one it moves least along."""
    flat = int(np.argmin(np.ptp(points, axis=0)))
    first, second = (i for i in range(3) if i != flat)
    return first, second


def plot_closed_loop(plan_path: np.ndarray, runs: Dict[str, object], title: str,
                     path: Path, spans: Sequence[Tuple[float, float]] = ()) -> Path:
    """Draw :func:`closed_loop_figure` into the PNG file ``path``; return it."""
    return _save(closed_loop_figure(plan_path, runs, title, spans), path)


def closed_loop_figure(plan_path: np.ndarray, runs: Dict[str, object], title: str,
                       spans: Sequence[Tuple[float, float]] = ()) -> Figure:
    """
    Compare control modes on one scenario: paths against the plan, tracking errors over time.

    Parameters
    ----------
    plan_path : ndarray, shape (k, 3)
        The planned contact points [m], drawn on the two odom axes it spans most (x-y on a
        floor, y-z on a wall of normal x).
    runs : dict of str to GraphRun or PlanTracking
        By label: anything with ``positions`` (j, 3) [m] and ``errors`` (j, 4) (time since
        the plan's start [s], along [m], cross [m], heading [rad]): runs of
        :func:`rolling_disk_ros.core.offline.graph_loop.run_graph` or bags read by
        :func:`rolling_disk_ros.bags.plan_tracking.plan_tracking`.
    title : str
        The scenario, for the figure's title.
    spans : sequence of (float, float)
        Time intervals [s since the plan's start] shaded on the error plots (a push).

    Returns
    -------
    Figure
        Three axes: the paths (plan dashed, then each run), the position tracking error
        hypot(along, cross) [mm] and the |heading tracking error| [deg] over time, both on a
        log scale (floored at 1e-9).

    """
    fig, (ax_path, ax_position, ax_heading) = plt.subplots(1, 3, figsize=(13, 4))
    a, b = _path_axes(np.vstack([plan_path] + [run.positions for run in runs.values()]))
    ax_path.plot(plan_path[:, a], plan_path[:, b], 'k--', label='plan', zorder=3)  # on top
    for label, run in runs.items():
        ax_path.plot(run.positions[:, a], run.positions[:, b], label=label)
        times = run.errors[:, 0]
        ax_position.semilogy(times, np.maximum(np.hypot(run.errors[:, 1], run.errors[:, 2]),
                                               1e-9) * 1e3, label=label)
        ax_heading.semilogy(times, np.maximum(np.degrees(np.abs(run.errors[:, 3])), 1e-9),
                            label=label)
    names = 'xyz'
    ax_path.set_xlabel(f'{names[a]} [m]')
    ax_path.set_ylabel(f'{names[b]} [m]')
    ax_path.set_aspect('equal', adjustable='datalim')
    ax_path.grid(True, alpha=0.3)
    ax_path.legend(loc='best', fontsize='small')
    ax_position.set_ylabel('position tracking error [mm]')
    ax_heading.set_ylabel('heading tracking error [deg]')
    for ax in (ax_position, ax_heading):
        for k, (start, end) in enumerate(spans):
            ax.axvspan(start, end, color='0.85', label=None if k else 'push')
        ax.set_xlabel('time since the plan start [s]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize='small')
    fig.suptitle(title)
    return fig


def comparison_figure(runs: Dict[str, PlanTracking], title: str) -> Figure:
    """
    Compare recorded runs against their plan: :func:`closed_loop_figure` of bags.

    Parameters
    ----------
    runs : dict of str to PlanTracking
        By label (the control mode), runs read by
        :func:`rolling_disk_ros.bags.plan_tracking.plan_tracking`; the first one's plan and
        pushes are drawn.
    title : str
        The scenario, for the figure's title.

    Returns
    -------
    Figure
        Each run labelled with its final position [mm] and heading [deg] errors to the goal;
        the start of each final correction a dotted line in the run's colour on the error plots.

    """
    labelled = {f'{label}: final {_length(run.final_position_error)}, '
                f'{np.degrees(run.final_heading_error):.3g} deg': run
                for label, run in runs.items()}
    first = next(iter(runs.values()))
    fig = closed_loop_figure(first.plan_points, labelled, title, push_spans(first))
    for ax in fig.axes[1:]:
        marked = False
        for line, run in list(zip(ax.get_lines(), labelled.values())):
            for start in run.plan_starts[1:]:
                ax.axvline(start, color=line.get_color(), linestyle=':', linewidth=1.0,
                           label=None if marked else 'correction starts')
                marked = True
        if marked:
            ax.legend(loc='best', fontsize='small')
    return fig


def _length(metres: float) -> str:
    """Return a distance [m] in mm below 1 m, else in m, to three digits."""
    return f'{metres:.3g} m' if metres >= 1.0 else f'{metres * 1e3:.3g} mm'


def plot_comparison(runs: Dict[str, PlanTracking], title: str, path: Path) -> Path:
    """Draw :func:`comparison_figure` into the PNG file ``path``; return it."""
    return _save(comparison_figure(runs, title), path)
