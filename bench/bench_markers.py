"""
Cost of what the simulator publishes for RViz: the surface mesh, the disk markers, TF.

Prints, for every config in config/: the time to mesh the surface with the simulator's
defaults (cube of half side 3 m around initial_position, 0.25 m cells), its triangle count and
the serialized size of the surface marker; then the per-message cost of building the odometry
(the baseline, what the simulator does at publish_rate anyway), the odometry with covariances,
the TF message of it (where tf2_msgs is installed) and the disk markers, and their serialized
sizes.

Run: ``python bench/bench_markers.py``.
"""

import glob
import os

import numpy as np
from rclpy.serialization import serialize_message

from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import read_parameters
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.surfaces.display_mesh import surface_mesh
from rolling_disk_ros.ros.conversions import diagonal_covariance, odometry_from_state
from rolling_disk_ros.ros.markers import disk_markers, surface_markers
from rolling_disk_ros.ros.transforms import TFMessage, transform_from_odometry
from timing import timed

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
REPEATS = 2000


def main():
    """Print the figures."""
    print(f'{"config":<18} {"mesh [s]":>9} {"triangles":>10} {"message [kB]":>13}')
    for path in sorted(glob.glob(os.path.join(CONFIG, '*.yaml'))):
        params = read_parameters(path)
        surface = surface_from_parameters(params)
        mesh, seconds = timed(lambda: surface_mesh(surface, params['initial_position'], 3.0,
                                                   0.25), 1)
        size = len(serialize_message(surface_markers(mesh, 0, 'odom').markers[0]))
        print(f'{os.path.basename(path):<18} {seconds:9.3f} {len(mesh.triangles):10d} '
              f'{size / 1e3:13.1f}')

    params = read_parameters(os.path.join(CONFIG, 'sphere.yaml'))
    sphere = surface_from_parameters(params)
    state = DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]), 3.0, 0.5)
    covariance = diagonal_covariance((1e-9,) * 6)
    rows = [('odometry (baseline)',
             lambda: odometry_from_state(sphere, 0.2, state, 1, 'odom', 'base_link')),
            ('odometry + covariances',
             lambda: odometry_from_state(sphere, 0.2, state, 1, 'odom', 'base_link',
                                         covariance, covariance)),
            ('disk + heading markers', lambda: disk_markers(sphere, 0.2, state, 1, 'odom'))]
    odom = rows[0][1]()
    if TFMessage is not None:
        rows.append(('TF message', lambda: TFMessage(
            transforms=[transform_from_odometry(odom)])))
    print(f'\n{"per message":<26} {"build [us]":>11} {"bytes":>7}')
    for name, build in rows:
        msg, seconds = timed(build, REPEATS)
        print(f'{name:<26} {seconds * 1e6:11.1f} {len(serialize_message(msg)):7d}')
    if TFMessage is None:
        print('(no tf2_msgs here: TF not measured)')


if __name__ == '__main__':
    main()
