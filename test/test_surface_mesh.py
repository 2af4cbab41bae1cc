"""
The surface mesh of the markers: vertices on M, a closed surface meshed without cracks.

References computed here: the sphere's area 4 pi R^2 and Euler characteristic 2, the surface's
own phi and projection, the outward normal from the gradient.
"""

from collections import Counter
import glob
import math
import os

import numpy as np
import pytest
from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import read_parameters
from rolling_disk_ros.core.surfaces import make_surface
from rolling_disk_ros.core.surfaces.display_mesh import MAX_CELLS_PER_SIDE, surface_mesh

CONFIGS = sorted(glob.glob(os.path.join(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__))), 'config', '*.yaml')))
#: Vertices are projections: on M to round-off [m].
ON_SURFACE = 1e-9


def _areas_and_normals(mesh):
    a, b, c = (mesh.vertices[mesh.triangles[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    return 0.5 * np.linalg.norm(cross, axis=1), cross, (a + b + c) / 3.0


def test_closed_sphere_is_watertight_and_outward():
    radius = 1.0
    sphere = make_surface('sphere', {'radius': radius, 'center': [0.5, 0.0, 0.0]})
    mesh = surface_mesh(sphere, (0.5, 0.0, 0.1), 1.5, 0.1)
    directed = Counter()
    for a, b, c in mesh.triangles:
        directed.update(((a, b), (b, c), (c, a)))
    edges = Counter()
    for (a, b), count in directed.items():
        edges[min(a, b), max(a, b)] += count
    # Every edge in exactly two triangles, run once each way: closed and consistently wound.
    assert set(edges.values()) == {2} and set(directed.values()) == {1}
    assert len(mesh.vertices) - len(edges) + len(mesh.triangles) == 2
    areas, normals, centroids = _areas_and_normals(mesh)
    # Inscribed flat triangles: a little less than the sphere's area.
    assert 0.99 * 4 * math.pi < areas.sum() < 4 * math.pi
    outward = np.einsum('ij,ij->i', normals, centroids - np.array([0.5, 0.0, 0.0]))
    assert np.all(outward > 0.0)


@pytest.mark.parametrize('config', CONFIGS, ids=os.path.basename)
def test_every_vertex_on_the_surface(config):
    params = read_parameters(config)
    surface = surface_from_parameters(params)
    center = np.array(params['initial_position'])
    mesh = surface_mesh(surface, center, 2.0, 0.25)
    assert len(mesh.triangles) > 100
    assert np.abs(surface.distance(mesh.vertices)).max() < ON_SURFACE
    assert max(np.linalg.norm(surface.project(v) - v) for v in mesh.vertices) < ON_SURFACE
    # Inside the cube (a vertex moves at most one cell onto M).
    assert np.abs(mesh.vertices - center).max() <= 2.0 + 0.25
    # Wound about the outward normal n = grad phi / |grad phi|.
    _, normals, centroids = _areas_and_normals(mesh)
    assert np.all(np.einsum('ij,ij->i', normals, surface.gradient(centroids)) > 0.0)
    # The start point is covered: some vertex is within a cell of it.
    assert np.linalg.norm(mesh.vertices - center, axis=1).min() < 0.25


def test_empty_and_refused_grids():
    plane = make_surface('plane', {})
    mesh = surface_mesh(plane, (0.0, 0.0, 5.0), 1.0, 0.1)
    assert mesh.vertices.shape == (0, 3) and mesh.triangles.shape == (0, 3)
    with pytest.raises(ValueError, match='cells per side'):
        surface_mesh(plane, (0.0, 0.0, 0.0), 1.0, 2.0 / (MAX_CELLS_PER_SIDE + 1) * 0.999)
    with pytest.raises(ValueError, match='positive'):
        surface_mesh(plane, (0.0, 0.0, 0.0), 1.0, 0.0)


def test_inside_of_a_pipe_faces_the_axis():
    # side: inside negates phi and n: the triangles face the body normal, towards the axis.
    pipe = make_surface('cylinder', {'radius': 1.0, 'side': 'inside'})
    mesh = surface_mesh(pipe, (1.0, 0.0, 0.0), 1.0, 0.2)
    _, normals, centroids = _areas_and_normals(mesh)
    assert len(mesh.triangles) > 100
    assert np.all(np.einsum('ij,ij->i', normals, pipe.normal(centroids)) > 0.0)
    assert np.all(np.einsum('ij,ij->i', normals, centroids * [1.0, 1.0, 0.0]) < 0.0)
    assert np.abs(np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1]) - 1.0).max() < ON_SURFACE
