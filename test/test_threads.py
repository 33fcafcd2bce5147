"""The tools and nodes run numpy with one BLAS thread unless the user set a count
(vbi_ros.threads); a process that imports the libraries itself keeps OpenBLAS's default."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from vbi_ros.threads import USER_VARIABLES

#: imports ``first``, then numpy, and prints the number of threads the process has
_PROBE = ("import importlib, os, sys; {first}import numpy; numpy.ones(3) @ numpy.ones(3); "
          "print(len(os.listdir('/proc/self/task')))")


def threads_after(first: str, **env) -> int:
    # none of this process's counts (a dask LocalCluster made in this process sets them
    # all in os.environ, for its workers, and leaves them there)
    base = {k: v for k, v in os.environ.items() if k not in USER_VARIABLES}
    out = subprocess.run([sys.executable, "-c", _PROBE.format(first=first)], env=dict(base, **env),
                         capture_output=True, text=True, check=True, timeout=60)
    return int(out.stdout.split()[-1])


def test_a_library_user_keeps_openblas_threads():
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: OpenBLAS starts no threads anyway")
    assert threads_after("import vbi_ros.physics.vbi; ") > 1


@pytest.mark.parametrize("first", ["import vbi_ros.cli; ",
                                   "from vbi_ros.nodes.launcher import install; install(); "],
                         ids=["cli", "node"])
def test_tools_and_nodes_start_one_blas_thread(first):
    assert threads_after(first) == 1


@pytest.mark.parametrize("variable", USER_VARIABLES)
def test_a_count_the_user_set_is_kept(variable):
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU")
    assert threads_after("import vbi_ros.cli; ", **{variable: "2"}) == 2
