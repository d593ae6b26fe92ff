"""OneLamp simulator: renders what a phone camera records of ceiling lamps and writes data sets.

Modules
-------
geometry
    Rotations, quaternions, pinhole projection with OpenCV distortion, exact disc conics.
render
    Rolling-shutter renderer (PWM and ITF signals, beacon, blur, noise, JPEG/PNG).
rss
    Photodiode RSS: Lambertian LoS (both model forms) and first-order wall/ceiling reflections.
nuisance
    True-vs-nominal camera, IMU, survey and pixel noise (defaults:
    docs/simulator.md#nuisance-model).
scenarios
    ``chen2024``, ``cheng2024``, ``hou2016`` and ``building``.
dataset
    Writer and reader of the data-set layout (``scenario.json``, ``truth.jsonl``, ``frames/``).
cli
    ``register(app)`` adds ``onelamp simulate``.

Nothing here imports the server: researchers install the client only. Submodules are imported
lazily so that ``client.sim.cli`` stays cheap to import.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["build_scenario", "generate_dataset", "load_dataset", "simulate"]

_LAZY = {
    "build_scenario": "client.sim.scenarios",
    "generate_dataset": "client.sim.dataset",
    "load_dataset": "client.sim.dataset",
    "simulate": "client.sim.dataset",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'client.sim' has no attribute {name!r}")
