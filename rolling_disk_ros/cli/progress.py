"""A progress bar on stderr for the long runs of ``rolling-disk`` (no dependency)."""

import sys
import time
from typing import Callable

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
