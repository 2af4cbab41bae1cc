"""Text the command-line summaries share (``plan``, ``simulate``): surface and phases."""

from typing import Any, Dict, List, Sequence


def surface_text(surface: Dict[str, Any]) -> str:
    """Return ``kind (name=value, ...)`` of a surface's ``describe()`` dict."""
    described = ', '.join(f'{k}={v}' for k, v in surface.items() if k != 'kind')
    return f"{surface['kind']} ({described})"


def phase_lines(phases: Sequence[Dict[str, Any]]) -> List[str]:
    """Return one line per phase: kind, start to end [s], angle [rad], peak rate [rad/s]."""
    return [f"  phase {i}: {phase['kind']:5s} {phase['start']:6.2f}-"
            f"{phase['start'] + phase['duration']:.2f} s  angle {phase['angle']:+.6f} "
            f"rad  peak rate {phase['peak_rate']:+.6f} rad/s"
            for i, phase in enumerate(phases, 1)]
