"""
Goals planned one at a time, in this process or in a pool of forked worker processes.

Where a surface has no closed-form geodesics, the numerical solver takes 0.1 s or more per goal,
so :func:`~rolling_disk_ros.core.feasibility.maneuver_layout.plan_maneuvers` plans those goal by
goal, optionally in ``jobs`` processes, and reports each one done to ``progress``.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Callable, Iterable, List, Optional

#: Goals handed to a pool worker at a time.
POOL_CHUNK = 4
#: progress(done, total): called after each goal planned one by one.
Progress = Callable[[int, int], None]
#: What the pool's workers plan with (set before the pool forks, so nothing is pickled but the
#: goals' indices and the results).
_POOL_TASK: Optional[Callable[[int], tuple]] = None


def _pool_goal(i: int) -> tuple:
    return _POOL_TASK(i)


def plan_each(plan_one: Callable[[int], tuple], count: int, progress: Optional[Progress],
              jobs: int) -> List[tuple]:
    """
    Return ``[plan_one(i) for i in range(count)]``, in ``jobs`` forked processes if > 1.

    ``plan_one`` is not pickled: the workers are forked once it is in place and only the
    indices and the results cross between the processes. ``progress(done, count)`` is called
    after each result, in this process.
    """
    global _POOL_TASK
    if jobs > 1 and count > 1:
        _POOL_TASK = plan_one
        try:
            with ProcessPoolExecutor(jobs, mp_context=get_context('fork')) as pool:
                results = pool.map(_pool_goal, range(count), chunksize=POOL_CHUNK)
                return _collect(results, progress, count)
        finally:
            _POOL_TASK = None
    return _collect((plan_one(i) for i in range(count)), progress, count)


def _collect(results: Iterable[tuple], progress: Optional[Progress], count: int) -> List[tuple]:
    planned = []
    for result in results:
        planned.append(result)
        if progress is not None:
            progress(len(planned), count)
    return planned
