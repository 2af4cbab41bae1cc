"""Wall time per call of a function, for the bench scripts (``from timing import timed``)."""

import time


def timed(function, repeats):
    """Return (result, mean seconds per call)."""
    start = time.perf_counter()
    for _ in range(repeats):
        result = function()
    return result, (time.perf_counter() - start) / repeats
