"""
The registry of surface kinds: one set of names for config files, node parameters and the CLI.

A kind registers with :func:`register_surface` (a class decorator) together with its
:class:`~rolling_disk_ros.core.surfaces.surface.ParameterSpec` tuple; :func:`make_surface`
builds one from named values, each checked against its spec.
"""

from __future__ import annotations

import math
from typing import Dict, Mapping, Optional, Tuple, Type

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.surfaces.surface import (INSIDE, InsideSurface, ParameterSpec,
                                                    ParameterValue, safe_unit, SIDE_PARAMETER,
                                                    Surface)

_REGISTRY: Dict[str, Type[Surface]] = {}


def register_surface(cls: Type[Surface]) -> Type[Surface]:
    """Class decorator adding a surface kind to the registry used by :func:`make_surface`."""
    _REGISTRY[cls.kind] = cls
    return cls


def surface_kinds() -> Tuple[str, ...]:
    """Names of the registered surface kinds."""
    return tuple(sorted(_REGISTRY))


def surface_parameters(kind: str) -> Tuple[ParameterSpec, ...]:
    """Parameter specs of a surface kind, ``side`` last (InvalidParameterError if unknown)."""
    return _surface_class(kind).parameters + (SIDE_PARAMETER,)


def _surface_class(kind: str) -> Type[Surface]:
    try:
        return _REGISTRY[kind]
    except KeyError:
        raise InvalidParameterError('surface', kind, ' | '.join(surface_kinds())) from None


def _coerce(spec: ParameterSpec, value: object) -> ParameterValue:
    if spec.is_string:
        if not isinstance(value, str) or not value.strip():
            raise InvalidParameterError(spec.name, value, spec.allowed)
        if spec.choices and value not in spec.choices:
            raise InvalidParameterError(spec.name, value, spec.allowed)
        return value
    if spec.is_vector:
        try:
            vector = tuple(float(v) for v in value)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise InvalidParameterError(spec.name, value, spec.allowed) from None
        if len(vector) != 3 or not all(math.isfinite(v) for v in vector):
            raise InvalidParameterError(spec.name, value, spec.allowed)
        if spec.direction:
            safe_unit(spec.name, vector)
        elif not all(spec.minimum <= v <= spec.maximum for v in vector):
            raise InvalidParameterError(spec.name, value, spec.allowed)
        return vector  # type: ignore[return-value]
    try:
        scalar = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameterError(spec.name, value, spec.allowed) from None
    if not (math.isfinite(scalar) and spec.minimum <= scalar <= spec.maximum):
        raise InvalidParameterError(spec.name, value, spec.allowed)
    return scalar


def make_surface(kind: str, params: Optional[Mapping[str, object]] = None) -> Surface:
    """
    Build a surface of a registered kind from named parameters.

    Parameters
    ----------
    kind : str
        One of :func:`surface_kinds`, e.g. 'plane' or 'sphere'.
    params : mapping, optional
        Parameter name to value (scalars, or 3-sequences for vectors). Missing ones take their
        defaults; unknown names are rejected. ``side: inside`` returns the
        :class:`InsideSurface` of the kind.

    Raises
    ------
    InvalidParameterError
        Unknown kind, unknown parameter name, or a value out of range.

    """
    cls = _surface_class(kind)
    given = dict(params or {})
    specs = {spec.name: spec for spec in surface_parameters(kind)}
    unknown = sorted(set(given) - set(specs))
    if unknown:
        raise InvalidParameterError(f'{kind} parameter', unknown[0], ', '.join(specs))
    values = {name: _coerce(spec, given.get(name, spec.default)) for name, spec in specs.items()}
    side = values.pop(SIDE_PARAMETER.name)
    surface = cls(**values)  # type: ignore[call-arg]
    return InsideSurface(surface) if side == INSIDE else surface
