"""
The reachability map as a PNG: phase time and adhesion margin of every goal, on the surface.

Three panels side by side, one colour map each: the shortest feasible phase time T of the
maneuver to each goal point (``phase_time: auto``; the maneuver lasts phases x T), its
smallest adhesion margin 1 - F_need / F_max at that T, and the smallest adhesion margin at rest
anywhere along the way (red below the margin kept: no phase time can keep it; negative: the
magnet cannot hold the robot somewhere on the path). A plane is drawn in its own coordinates
(u along the start heading); a curved surface in 3-D, its grid cells coloured, and flat in its
chart. Unreachable goals are grey (crossed when few), goals the planner refuses (command horizon)
crossed in red, the start is a black star. matplotlib runs with the Agg backend: no display is
needed.
"""

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use('Agg')

from matplotlib import cm  # noqa: E402, I100, I202 - the backend must be chosen first
from matplotlib.colors import Normalize, TwoSlopeNorm  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rolling_disk_ros.core.feasibility.goal_grid import GoalGrid  # noqa: E402
from rolling_disk_ros.core.feasibility.reachability import Reach  # noqa: E402

#: Figure resolution [dots per inch].
DPI = 110
#: Colour of unreachable cells (RGBA).
UNREACHABLE = (0.75, 0.75, 0.75, 1.0)
#: Colour maps: phase time (short is good: light), adhesion margin (near zero is bad: dark),
#: holding margin at rest (red: below the margin kept, so no phase time is feasible).
TIME_MAP, MARGIN_MAP, HOLD_MAP = 'viridis_r', 'magma', 'RdYlGn'
#: The holding margin's colours span its values, and at least this either side of the margin
#: kept (red below it, green above).
HOLD_SPAN = 1e-3
#: Smallest and largest elevation of the 3-D view [deg] (it looks at the start from its side
#: of the surface, from above or below).
VIEW_ELEVATION = (20.0, 60.0)
#: Unreachable goals beyond this many are not crossed one by one (the grey says it).
MAX_MARKERS = 300


def _colours(values: np.ndarray, norm: Normalize, name: str) -> np.ndarray:
    colours = matplotlib.colormaps[name](norm(np.nan_to_num(values)))
    colours[~np.isfinite(values)] = UNREACHABLE
    return colours


def _norm(values: np.ndarray) -> Normalize:
    finite = values[np.isfinite(values)]
    if not finite.size:
        return Normalize(0.0, 1.0)
    low, high = float(finite.min()), float(finite.max())
    return Normalize(low, high if high > low else low + 1.0)


def _refused(reach: Reach, shape: Sequence[int]) -> np.ndarray:
    return np.array(['planner refuses' in r for r in reach.reasons]).reshape(shape)


def plot_reach(grid: GoalGrid, reach: Reach, start: np.ndarray, margin: float, title: str,
               path: Path) -> Path:
    """
    Draw the map of ``reach`` over ``grid`` into ``path`` (PNG); return ``path``.

    A plane gets one row: phase time and adhesion margin in its own coordinates. A curved
    surface gets two: the surface in 3-D seen from above the start, and the grid's chart (u, v)
    flat, which shows the far side too.

    Parameters
    ----------
    grid : GoalGrid
        The goal points, shape (rows, cols, 3).
    reach : Reach
        Its results, in the order of ``grid.points.reshape(-1, 3)``.
    start : ndarray, shape (3,)
        The start point [m].
    margin : float
        The margin the search kept (``phase_time_margin``): the holding margin's colours turn
        red below it.
    title : str
        The figure's title (surface, robot).
    path : Path
        Where to write the PNG.

    """
    shape = grid.points.shape[:2]
    times = reach.phase_time.reshape(shape)
    hold = reach.hold_margin.reshape(shape)
    finite = hold[np.isfinite(hold)]
    lowest, highest = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    moving = np.where(reach.phases.reshape(shape) > 0, times, np.nan)
    panels = ((times, _norm(moving), 'shortest phase time T [s]', TIME_MAP),
              (reach.adhesion_margin.reshape(shape), Normalize(0.0, 1.0),
               'adhesion margin 1 - F_need / F_max at T', MARGIN_MAP),
              (hold, TwoSlopeNorm(margin, min(lowest, margin - HOLD_SPAN),
                                  max(highest, margin + HOLD_SPAN)),
               f'adhesion margin at rest along the way (red: below {margin:g})', HOLD_MAP))
    reachable = reach.reachable.reshape(shape)
    refused = _refused(reach, shape)
    rows, columns = 1 if grid.planar else 2, len(panels)
    fig = plt.figure(figsize=(6.0 * columns, 5.2 * rows))
    for k, (values, norm, label, name) in enumerate(panels):
        mappable = cm.ScalarMappable(norm=norm, cmap=name)
        if not grid.planar:
            ax = fig.add_subplot(rows, columns, k + 1, projection='3d')
            _curved(ax, grid, values, norm, name, reachable, refused, start)
            fig.colorbar(mappable, ax=ax, shrink=0.7, label=label)
        ax = fig.add_subplot(rows, columns, k + 1 + columns * (rows - 1))
        _chart(ax, grid, values, norm, name, reachable, refused, start)
        fig.colorbar(mappable, ax=ax, shrink=0.9, label=label)
    fig.suptitle(f'{title}: {int(reachable.sum())} of {reachable.size} goals reachable '
                 '(grey x: unreachable, red x: the planner refuses the plan)', fontsize='medium')
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _chart(ax, grid: GoalGrid, values: np.ndarray, norm: Normalize, name: str,
           reachable: np.ndarray, refused: np.ndarray, start: np.ndarray) -> None:
    """Draw the grid's chart (u, v) flat: a plane in its own coordinates around the start."""
    ax.pcolormesh(grid.u, grid.v, _colours(values, norm, name).transpose(1, 0, 2),
                  shading='nearest')
    uu, vv = np.meshgrid(grid.u, grid.v, indexing='ij')
    for mask, colour in ((~reachable & ~refused, 'dimgray'), (refused, 'red')):
        if 0 < mask.sum() <= MAX_MARKERS:
            ax.plot(uu[mask], vv[mask], 'x', color=colour, markersize=3, linestyle='none')
    if grid.planar:
        ax.plot([0.0], [0.0], '*', color='black', markersize=12, label='start')
        ax.set_aspect('equal')
    else:
        # The chart of a curved surface is not inverted: the star marks the goal nearest the
        # start.
        with np.errstate(invalid='ignore'):
            distance = np.linalg.norm(grid.points - start, axis=-1)
        i, j = np.unravel_index(np.nanargmin(distance), distance.shape)
        ax.plot([grid.u[i]], [grid.v[j]], '*', color='black', markersize=12,
                label='start (nearest goal)')
    ax.legend(loc='upper right', fontsize='small')
    ax.set_xlabel(grid.labels[0])
    ax.set_ylabel(grid.labels[1])


def _curved(ax, grid: GoalGrid, values: np.ndarray, norm: Normalize, name: str,
            reachable: np.ndarray, refused: np.ndarray, start: np.ndarray) -> None:
    """Draw a curved surface in 3-D, its grid cells coloured by the goal at their corner."""
    points, colours = grid.points, _colours(values, norm, name)
    closed_points, closed_colours = points, colours
    for axis, periodic in enumerate(grid.periodic):
        if periodic:  # close the seam: the first row (column) once more at the end
            first = [slice(None)] * 2
            first[axis] = slice(0, 1)
            closed_points = np.concatenate((closed_points, closed_points[tuple(first)]), axis)
            closed_colours = np.concatenate((closed_colours, closed_colours[tuple(first)]),
                                            axis)
    ax.plot_surface(closed_points[..., 0], closed_points[..., 1], closed_points[..., 2],
                    facecolors=closed_colours, rstride=1, cstride=1,
                    linewidth=0.0, antialiased=False, shade=False)
    for mask, colour in ((~reachable & ~refused & np.all(np.isfinite(points), axis=-1),
                          'dimgray'), (refused, 'red')):
        if 0 < mask.sum() <= MAX_MARKERS:
            ax.scatter(*points[mask].T, marker='x', color=colour, s=6, depthshade=False)
    ax.scatter(*start, marker='*', color='black', s=120, depthshade=False)
    finite = points[np.all(np.isfinite(points), axis=-1)]
    if finite.size:
        low, high = finite.min(axis=0), finite.max(axis=0)
        ax.set_box_aspect(np.maximum(high - low, 1e-3 * float(np.max(high - low))))
    middle = 0.5 * (low + high) if finite.size else start
    d = start - middle
    elevation = float(np.degrees(np.arctan2(d[2], np.hypot(d[0], d[1]))))
    ax.view_init(elev=math.copysign(min(max(abs(elevation), VIEW_ELEVATION[0]),
                                        VIEW_ELEVATION[1]), elevation),
                 azim=float(np.degrees(np.arctan2(d[1], d[0]))))
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
