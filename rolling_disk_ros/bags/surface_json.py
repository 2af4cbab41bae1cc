"""
The surface a run took place on, as a JSON string stored with the run.

A bag carries its surface in one of two places, both read by ``rolling-disk analyze``:

- the latched topic :data:`SURFACE_TOPIC` (std_msgs/String, transient local), published by the
  simulator, holding :func:`surface_to_json` of its surface;
- the bag's ``custom_data`` (``metadata.yaml``) under :data:`CUSTOM_DATA_KEY`, written by
  ``rolling-disk record --surface ... --param ...`` or ``--params-file``.

The JSON object is :meth:`Surface.describe`: ``{"kind": "sphere", "radius": 2.0,
"center": [0.0, 0.0, 0.0]}``.
"""

import json
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence, Tuple

from rolling_disk_ros.config_files import read_parameters
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.surfaces import make_surface, Surface

#: Relative name of the latched topic with the simulator's surface description.
SURFACE_TOPIC = 'surface_description'
#: Key of the surface description in a bag's custom_data.
CUSTOM_DATA_KEY = 'rolling_disk_ros.surface'


def surface_to_json(surface: Surface) -> str:
    """Return the surface's kind and parameters as a one-line JSON object."""
    return json.dumps(surface.describe(), sort_keys=True)


def surface_from_json(text: str) -> Surface:
    """
    Build the surface a :func:`surface_to_json` string describes.

    Raises
    ------
    InvalidParameterError
        If the text is not a JSON object with a known ``kind`` and valid parameters.

    """
    try:
        description = json.loads(text)
    except (TypeError, ValueError):
        raise InvalidParameterError('surface description', text, 'a JSON object') from None
    if not isinstance(description, dict) or 'kind' not in description:
        raise InvalidParameterError('surface description', text, 'a JSON object with "kind"')
    params = dict(description)
    return make_surface(str(params.pop('kind')), params)


def surface_from_parameters(parameters: Mapping[str, object]) -> Surface:
    """
    Build the surface from flattened node parameters (``surface.kind``, ``surface.<name>``).

    This is the form :func:`rolling_disk_ros.config_files.read_parameters` returns.

    Raises
    ------
    InvalidParameterError
        If ``surface.kind`` is missing or unknown, or a parameter is out of range.

    """
    if 'surface.kind' not in parameters:
        raise InvalidParameterError('surface.kind', None, 'a surface kind in the parameters')
    params = {key[len('surface.'):]: value for key, value in parameters.items()
              if key.startswith('surface.') and key != 'surface.kind'}
    return make_surface(str(parameters['surface.kind']), params)


def surface_from_options(kind: Optional[str], params: Sequence[Tuple[str, object]],
                         params_file: Optional[str]) -> Optional[Surface]:
    """
    Return the surface of ``--surface KIND --param N=V ...`` or of a params file.

    ``--surface`` and ``--param`` override the file's values. Returns None if neither is given.

    Raises
    ------
    InvalidParameterError
        Unknown kind or parameter, or a value out of range.
    OSError
        The params file cannot be read.

    """
    parameters: Dict[str, object] = {}
    if params_file:
        parameters.update(read_parameters(Path(params_file)))
    if kind:
        if parameters.get('surface.kind') not in (None, kind):
            parameters = {k: v for k, v in parameters.items() if not k.startswith('surface.')}
        parameters['surface.kind'] = kind
    parameters.update({f'surface.{name}': value for name, value in params})
    if 'surface.kind' not in parameters:
        if params:
            raise InvalidParameterError('--param', params[0][0], 'with --surface or a file')
        return None
    return surface_from_parameters(parameters)
