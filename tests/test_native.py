"""server/native.py: no BLAS worker thread runs (or spins) beside the thread that asked.

Each case runs in a fresh interpreter, since what matters is the order of the imports: one
128x128 product (OpenBLAS threads it) and a pause in which a spinning worker would keep
burning, then the CPU of every thread but the main one, from /proc/self/task/*/schedstat.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, sys, threading, time
from pathlib import Path
sys.path.insert(0, {root!r})
how = {how!r}
if how == "entry point":
    import server.main  # exports ONELAMP_BLAS_THREADS (default 1) before numpy loads
elif how == "start-up":
    import numpy, scipy.linalg, cv2  # every BLAS loaded with a worker per core
    from server.native import size_native_pools
    size_native_pools(1, 1)
else:
    import numpy, scipy.linalg, cv2
import numpy as np

def others():
    main = threading.get_native_id()
    out = 0
    for task in Path("/proc/self/task").iterdir():
        if int(task.name) != main:
            out += int((task / "schedstat").read_text().split()[0])
    return out

a = np.random.default_rng(0).random((128, 128))
time.sleep(0.3)  # setting the limit wakes the workers once; let that spin end
before = others()
for _ in range(5):
    a @ a
    time.sleep(0.05)
print(json.dumps({{"others_ms": (others() - before) / 1e6,
                  "threads": len(list(Path("/proc/self/task").iterdir()))}}))
"""


def _run(how: str, **env: str) -> dict:
    full = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        full.pop(name, None)
    full.update(env)
    out = subprocess.run(
        [sys.executable, "-c", CHILD.format(root=str(ROOT), how=how)],
        capture_output=True,
        text=True,
        check=True,
        env=full,
    )
    result: dict = json.loads(out.stdout.strip().splitlines()[-1])
    return result


@pytest.mark.slow  # a fresh interpreter with numpy, scipy and OpenCV per case
@pytest.mark.parametrize("how", ["entry point", "start-up"])
def test_no_blas_worker_runs_beside_the_caller(how: str) -> None:
    result = _run(how)
    assert result["others_ms"] < 1.0, result


@pytest.mark.slow  # a fresh interpreter with numpy, scipy and OpenCV per case
def test_the_entry_point_starts_no_blas_workers() -> None:
    assert _run("entry point")["threads"] == 1


@pytest.mark.slow  # a fresh interpreter with numpy, scipy and OpenCV per case
def test_onelamp_blas_threads_sizes_the_pool() -> None:
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: OpenBLAS starts no worker")
    assert _run("entry point", ONELAMP_BLAS_THREADS="2")["threads"] > 1


@pytest.mark.slow  # a fresh interpreter with numpy, scipy and OpenCV per case
def test_unbounded_a_worker_does_run() -> None:
    """The control: without either step the product is shared (and the worker spins)."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: OpenBLAS starts no worker")
    assert _run("unbounded")["others_ms"] > 1.0
