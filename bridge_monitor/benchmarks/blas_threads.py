"""Pin BLAS threads from --blas-threads N (default 1; 0 keeps the environment's) at import.

Import it before numpy in a benchmark script (`import blas_threads  # noqa: F401`). The
identification's matrices are small (60 x 60): a multi-threaded OpenBLAS on a loaded machine
spends longer synchronizing threads than computing.
"""

from __future__ import annotations

import os
import sys


def pin_from_argv(argv: list[str] | None = None) -> str:
    """Set OPENBLAS/OMP/MKL_NUM_THREADS from --blas-threads in argv; return the value used."""
    argv = sys.argv if argv is None else argv
    n = "1"
    for i, a in enumerate(argv):
        if a == "--blas-threads" and i + 1 < len(argv):
            n = argv[i + 1]
        elif a.startswith("--blas-threads="):
            n = a.split("=", 1)[1]
    if n != "0":
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = n
    return n


pin_from_argv()
