"""The server process's native thread pools (BLAS, OpenCV), sized deliberately.

OpenBLAS starts a worker per core when it loads and, after handing them a matrix operation,
lets them spin-wait for the next one for a while (~0.1 s) before they sleep. The service's
products are small (the stripe decoder's least squares, a pose, a covariance), so a second
BLAS thread buys no speed; its spinning made a 12 MP frame request cost 130-180 ms of CPU
instead of 50 (issue 14) and took a core from the next request. A worker's parallelism
comes from its requests (the CPU pools of server/api/concurrency.py and more uvicorn
workers), so every native pool is 1 by default: ``ONELAMP_BLAS_THREADS`` and
``ONELAMP_OPENCV_THREADS`` change that.

Two steps, since either alone leaves a gap:

* :func:`export_blas_threads`, from the entry points (``python -m server``, which uvicorn's
  worker processes inherit, and ``server.main``) before numpy is imported: BLAS libraries read
  ``OPENBLAS_NUM_THREADS`` etc. when they load, so no idle workers are even started, and a
  library first loaded later (lazily, by a request) is sized too;
* :func:`size_native_pools`, from the app's start-up: ``threadpoolctl`` sets every BLAS and
  OpenMP library already loaded (numpy's, scipy's and OpenCV's own OpenBLAS here), whoever
  started the process (an embedding ASGI server, a test), and OpenCV's pool.
"""

from __future__ import annotations

import os

# What the BLAS builds numpy, scipy and OpenCV ship with (OpenBLAS, MKL, OpenMP ones) read.
BLAS_ENV = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def export_blas_threads(threads: int) -> None:
    """Put ``threads`` in the BLAS environment; call before numpy is imported. Overrides what
    is there, so the libraries loaded later agree with :func:`size_native_pools`."""
    for name in BLAS_ENV:
        os.environ[name] = str(threads)


def export_from_environment() -> None:
    """:func:`export_blas_threads` of ``ONELAMP_BLAS_THREADS`` (default 1), read without the
    settings model (whose import must not pull numpy in first)."""
    raw = os.environ.get("ONELAMP_BLAS_THREADS", "").strip()
    export_blas_threads(int(raw) if raw.isdigit() and int(raw) > 0 else 1)


def size_native_pools(blas_threads: int, opencv_threads: int) -> None:
    """Limit every loaded BLAS/OpenMP pool and OpenCV's, process-wide, for the process's life."""
    import cv2
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=blas_threads)
    cv2.setNumThreads(opencv_threads)
