"""
What the benchmarks read of the machine: a process's CPU time from /proc and the load.

Shared by the bench scripts (they run with bench/ on the path, so ``from proc_cpu import ...``).
"""

import glob
import os

#: Clock ticks per second of /proc/<pid>/stat times.
TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(process):
    """User + system CPU time [s] of ``process`` (anything with a ``pid``) so far."""
    with open(f'/proc/{process.pid}/stat') as stat:
        # The command name, in parentheses, may hold spaces: the fields follow its ')'.
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def schedstat_seconds(process):
    """CPU time [s] of every thread of ``process`` so far, to the ns (/proc/<pid>/task/*)."""
    total = 0
    for path in glob.glob(f'/proc/{process.pid}/task/*/schedstat'):
        try:
            with open(path) as stat:
                total += int(stat.read().split()[0])
        except (OSError, ValueError):
            pass  # a thread that ended meanwhile
    return total / 1e9


def load_line():
    """Return 'load average (1, 5, 15 min): a, b, c on N CPUs' for a benchmark's output."""
    return ('load average (1, 5, 15 min): ' + ', '.join(f'{v:.2f}' for v in os.getloadavg())
            + f' on {os.cpu_count()} CPUs')
