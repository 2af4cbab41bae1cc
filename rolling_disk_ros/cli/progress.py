"""
Progress displays of the long runs of ``rolling-disk`` (no dependency).

:func:`progress_bar` draws ``done/total`` on stderr (the bag reader, the reachability search);
:class:`PhaseProgress` shows which phase of a plan runs, on stdout (``demo``).
"""

import sys
import time
from typing import Callable, Sequence

#: Width of the bar [characters].
PROGRESS_WIDTH = 30

#: progress(done, total), as the bag reader and the reachability search call it.
ProgressCallback = Callable[[int, int], None]


def progress_bar(label: str) -> ProgressCallback:
    """
    Return ``progress(done, total)`` drawing ``label [#####.....] done/total`` on stderr.

    The line is redrawn in place (carriage return) with the time left estimated from the rate
    so far, and ended with a newline when ``done`` reaches ``total``.
    """
    started = time.monotonic()

    def progress(done: int, total: int) -> None:
        filled = int(PROGRESS_WIDTH * done / total) if total else PROGRESS_WIDTH
        elapsed = time.monotonic() - started
        left = ''
        if 0 < done < total:
            left = f', {elapsed * (total - done) / done:.0f} s left'
        end = '\n' if done >= total else ''
        print(f'\r{label} [{"#" * filled}{"." * (PROGRESS_WIDTH - filled)}] {done}/{total}'
              f'{left}   ', end=end, file=sys.stderr, flush=True)

    return progress


class PhaseProgress:
    """Shows which phase runs: a bar on a terminal, one line per phase otherwise."""

    WIDTH = PROGRESS_WIDTH

    def __init__(self, phases: Sequence, total: float) -> None:
        self.phases = phases
        self.total = total
        self.current = -1
        self.tty = sys.stdout.isatty()

    def show(self, elapsed_ns: int) -> None:
        """Update the display for the time since the plan's start [ns]."""
        t = max(0.0, elapsed_ns / 1e9)
        index = next((i for i, p in enumerate(self.phases) if t < p.start + p.duration),
                     len(self.phases) - 1)
        phase = self.phases[index]
        label = (f'phase {index + 1}/{len(self.phases)} {phase.kind} '
                 f'{phase.angle:+.4f} rad')
        if self.tty:
            filled = int(self.WIDTH * min(t / self.total, 1.0)) if self.total else self.WIDTH
            print(f'\r  [{"#" * filled}{"." * (self.WIDTH - filled)}] t = {t:6.2f} s  '
                  f'{label}   ', end='', flush=True)
        elif index != self.current:
            print(f'  t = {t:.2f} s: {label}', flush=True)
        self.current = index

    def finish(self) -> None:
        """End the bar's line."""
        if self.tty and self.current >= 0:
            print(flush=True)
