"""
Find and read the package's parameter files (``config/*.yaml``).

The files are installed to ``share/rolling_disk_ros/config`` by colcon and by pip, and sit at
the top of the source tree in an editable install; all three places are searched.
"""

from pathlib import Path
import sys
from typing import Dict, List

import yaml

PACKAGE = 'rolling_disk_ros'


def config_directories() -> List[Path]:
    """Candidate config directories, most specific first."""
    candidates = [Path(__file__).resolve().parent.parent / 'config',
                  Path(sys.prefix) / 'share' / PACKAGE / 'config']
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.insert(0, Path(get_package_share_directory(PACKAGE)) / 'config')
    except (ImportError, LookupError, OSError, ValueError):  # no ament index, or not in it
        pass
    return [c for c in candidates if c.is_dir()]


def example_names() -> List[str]:
    """Names of the example files found (``flat``, ``sphere``, ...)."""
    return sorted({p.stem for d in config_directories() for p in d.glob('*.yaml')})


def config_path(name: str) -> Path:
    """Path of ``config/<name>.yaml``; FileNotFoundError naming the places searched."""
    directories = config_directories()
    for directory in directories:
        path = directory / f'{name}.yaml'
        if path.is_file():
            return path
    raise FileNotFoundError(f'no config {name}.yaml in {", ".join(map(str, directories))}')


def read_parameters(path: Path) -> Dict[str, object]:
    """
    Read the wildcard (``/**``) parameters of a ROS 2 parameter file, flattened with dots.

    ``{'surface': {'kind': 'plane'}}`` becomes ``{'surface.kind': 'plane'}``, the names the
    nodes declare.
    """
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream) or {}
    section = document.get('/**', {}).get('ros__parameters', {})
    flat: Dict[str, object] = {}

    def walk(prefix: str, value: object) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                walk(f'{prefix}{key}.', item)
        else:
            flat[prefix[:-1]] = value

    walk('', section)
    return flat
