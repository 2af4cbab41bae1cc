"""
Unit vectors and signed angles in a tangent plane, computed in the tests independently of the core.

The planner tests derive the expected phases of a maneuver from these: the direction of a chord
projected on the tangent plane of the normal n, and the signed angle between two headings in a
tangent basis (e1, n x e1) of n.
"""

import math

import numpy as np


def unit(v):
    """Return ``v`` (shape (3,)) divided by its length."""
    return np.asarray(v, dtype=float) / np.linalg.norm(v)


def tangent_unit(v, n):
    """Return the unit direction of ``v`` projected on the plane normal to the unit ``n``."""
    v = np.asarray(v, dtype=float)
    return unit(v - (v @ n) * n)


def signed_angle(a, b, n):
    """
    Return the angle [rad] in [-pi, pi] turning ``a`` into ``b`` about the unit normal ``n``.

    Both are read in the tangent basis e1 = ``a`` projected and unit, e2 = n x e1:
    atan2(b . e2, b . e1).
    """
    e1 = tangent_unit(a, n)
    return math.atan2(b @ np.cross(n, e1), b @ e1)
