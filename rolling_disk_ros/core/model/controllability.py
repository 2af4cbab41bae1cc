"""
Controllability at equilibria: the paper's Lie brackets (section III) on any surface.

With z = (x, gamma, w_r, w_s), drift f and input fields g1 = e_{w_r}, g2 = e_{w_s} as in (8),
at an equilibrium (w_r = w_s = 0) with kappa = gamma^T N gamma the brackets are

    [g1, f]            = (r gamma, -r kappa n, 0, 0)
    [g2, f]            = (0, S(n) gamma, 0, 0)
    [g2, [f, [g1, f]]] = (r S(n) gamma,
                          -r gamma^T (N + N^T) S(n) gamma n - r S(N gamma) gamma, 0, 0)

(the last from [f, [g1, f]] = D[g1, f] f - Df [g1, f] differentiated along g2; at the
equilibrium f = 0 and only the w_s-derivative survives). On the plane and the sphere these
reduce to the paper's expressions in sections IV-A and V-A.
"""

from __future__ import annotations

import numpy as np

from rolling_disk_ros.core.surfaces import Surface

#: Singular values below this fraction of the largest count as zero in the rank.
RANK_TOLERANCE = 1e-9


def equilibrium_brackets(surface: Surface, radius: float, position: np.ndarray,
                         heading: np.ndarray) -> np.ndarray:
    """
    Evaluate the fields g1, g2, [g1,f], [g2,f], [g2,[f,[g1,f]]] at (x, gamma, 0, 0).

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m].
    position, heading : ndarray, shape (3,)
        An equilibrium configuration (x on M, gamma unit tangent).

    Returns
    -------
    ndarray, shape (5, 8)
        One field per row, in the state coordinates (x, gamma, w_r, w_s).

    """
    n, shape = surface.normal_and_shape_operator(position)
    gamma = heading
    kappa = float(gamma @ shape @ gamma)
    turn = np.cross(n, gamma)
    fields = np.zeros((5, 8))
    fields[0, 6] = 1.0
    fields[1, 7] = 1.0
    fields[2, :3] = radius * gamma
    fields[2, 3:6] = -radius * kappa * n
    fields[3, 3:6] = turn
    fields[4, :3] = radius * turn
    fields[4, 3:6] = (-radius * float(gamma @ (shape + shape.T) @ turn) * n
                      - radius * np.cross(shape @ gamma, gamma))
    return fields


def controllability_rank(surface: Surface, radius: float, position: np.ndarray,
                         heading: np.ndarray, tolerance: float = RANK_TOLERANCE) -> int:
    """Rank of :func:`equilibrium_brackets`; 5 means the paper's rank condition holds."""
    singular = np.linalg.svd(equilibrium_brackets(surface, radius, position, heading),
                             compute_uv=False)
    return int(np.sum(singular > tolerance * singular[0]))
