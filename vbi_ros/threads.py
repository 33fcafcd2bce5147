"""One BLAS thread per vbi_ros process, unless the user chose otherwise.

numpy's and scipy's wheels bundle OpenBLAS, which starts one thread per core when it
loads.  vbi_ros's processes gain nothing from them: the matrices they factor are small
(dense up to :data:`vbi_ros.physics.linalg.DENSE_LIMIT` DOFs, banded beyond, where
LAPACK's banded routines run on one thread anyway), and a pipeline runs several
processes on few cores.  The threads cost CPU all the same: on the project's 2-core
machine ~0.1 s per process start (``python -c "import numpy"``: 0.33 s CPU, 0.22 s with
one thread; wall time unchanged), which was a third of a ``vbi-simulate`` run's CPU
(docs/performance.md).

:func:`one_blas_thread` is called by the command-line tools (``vbi_ros.cli``) and the
node entry points (:func:`vbi_ros.nodes.launcher.install`) before numpy is imported; a
process that imports the libraries itself is left alone.  dask's worker processes get
the same setting from dask (``distributed.nanny.pre-spawn-environ``).
"""
from __future__ import annotations

import os

#: OpenBLAS's thread count, read once when the library loads
VARIABLE = "OPENBLAS_NUM_THREADS"
#: every variable OpenBLAS takes its thread count from, first match wins; a user who set
#: any of them chose a count
USER_VARIABLES = (VARIABLE, "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def one_blas_thread() -> None:
    """``OPENBLAS_NUM_THREADS=1`` in this process's environment (and its children's)
    unless one of :data:`USER_VARIABLES` is set already; no effect once numpy has loaded
    OpenBLAS."""
    if not any(os.environ.get(name) for name in USER_VARIABLES):
        os.environ[VARIABLE] = "1"
