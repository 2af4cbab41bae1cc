"""
The dynamic simulator's contact status in a bag: mode, forces and slip over time.

The simulator with ``model: dynamic`` publishes on ``/diagnostics`` a status named
``<node>: contact`` whose message begins with the mode (``stick``, ``slip``, ``detached``) and
whose values are ``normal_force`` F_c [N], ``traction`` [N], ``friction_limit`` mu_s F_c [N] and
``slip_speed`` [m/s] (docs/simulator.md).
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

#: Status names end with this.
CONTACT_SUFFIX = ': contact'
#: The modes, in the order of their codes (0, 1, 2) in :attr:`ContactData.modes`.
MODES = ('stick', 'slip', 'detached')
#: The values of a contact status.
CONTACT_KEYS = ('normal_force', 'traction', 'friction_limit', 'slip_speed')


@dataclass
class ContactData:
    """
    Contact statuses of a run.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Status times [s] (the run's time axis).
    modes : ndarray of int, shape (k,)
        Index into :data:`MODES`.
    values : dict of str to ndarray, shape (k,)
        :data:`CONTACT_KEYS` (N, N, N, m/s); NaN where a status lacked one.

    """

    times: np.ndarray
    modes: np.ndarray
    values: Dict[str, np.ndarray]

    def events(self) -> List[Dict[str, object]]:
        """Every change of mode (the first status included): ``{'time': s, 'mode': name}``."""
        changes = [0] + [i for i in range(1, len(self.modes))
                         if self.modes[i] != self.modes[i - 1]]
        return [{'time': float(self.times[i]), 'mode': MODES[int(self.modes[i])]}
                for i in changes if len(self.modes)]


def contact_sample(message) -> Optional[Tuple[int, Dict[str, float]]]:
    """(mode code, values) of a DiagnosticArray's contact status, or None if it has none."""
    for status in message.status:
        if not status.name.endswith(CONTACT_SUFFIX):
            continue
        mode = status.message.split(':', 1)[0].strip()
        if mode not in MODES:
            continue
        values = {}
        for item in status.values:
            if item.key in CONTACT_KEYS:
                try:
                    number = float(item.value)
                except ValueError:
                    continue
                values[item.key] = number if math.isfinite(number) else math.nan
        return MODES.index(mode), values
    return None


def contact_data(times: Sequence[float],
                 samples: Sequence[Tuple[int, Dict[str, float]]]) -> Optional[ContactData]:
    """Arrays of the samples at ``times`` [s] (sorted here); None if there are none."""
    if not samples:
        return None
    order = np.argsort(np.asarray(times, dtype=float), kind='stable')
    return ContactData(
        times=np.asarray(times, dtype=float)[order],
        modes=np.array([samples[i][0] for i in order], dtype=int),
        values={key: np.array([samples[i][1].get(key, math.nan) for i in order])
                for key in CONTACT_KEYS})
