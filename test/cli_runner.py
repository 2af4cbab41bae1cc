"""
The ``rolling-disk`` command line as the tests run it.

Either in a fresh interpreter, to completion (``run_cli``, ``simulate``, ``simulate_json``), or
as a process started by conftest's ``start_executable`` and awaited with a deadline
(``wait_for_exit``, for ``rolling-disk demo``).
"""

import json
import subprocess

import pytest
from rolling_disk_ros.graph.processes import cli_argv

#: Deadline of one ``rolling-disk simulate`` [s]: the dynamic model's slowest runs, on two busy
#: cores.
SIMULATE_TIMEOUT = 300.0


def run_cli(*args, env=None, timeout=120.0):
    """
    Run ``rolling-disk ARGS`` in a fresh interpreter; return its ``CompletedProcess``.

    ``env`` is the subprocess's environment (None: this one's); stdout and stderr are text.
    """
    return subprocess.run(cli_argv(*args), env=env, capture_output=True, text=True,
                          timeout=timeout)


def simulate(*args):
    """Run ``rolling-disk simulate ARGS``; return its ``CompletedProcess``."""
    return run_cli('simulate', *args, timeout=SIMULATE_TIMEOUT)


def simulate_json(*args):
    """Run ``rolling-disk simulate ARGS --json``; check it printed one line, return that object."""
    done = simulate(*args, '--json')
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('\n') == 1
    return json.loads(done.stdout)


def wait_for_exit(process, timeout):
    """
    Wait for a started ``process`` (conftest's PackageProcess) to exit; return its exit code.

    Fail the test, with the process's stderr and stdout, if it runs longer than ``timeout`` [s].
    """
    try:
        return process.popen.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{process.name} did not finish in {timeout} s\n{process.describe()}\n'
                    f'{process.stdout()}')
