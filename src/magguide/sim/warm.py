"""Compile the step kernels into numba's on-disk cache ahead of the first simulation.

``python -m magguide.sim.warm [digital] [continuous]`` (both by default) needs only numpy
and numba: ``make demo`` runs it while pip installs the rest of the dependencies, so that
a fresh clone's first simulation finds its kernel compiled (~10 s otherwise). Each kernel
is called once on empty arrays of exactly the types :class:`~magguide.sim.engine.Engine`
passes (one compiled signature serves every topology, scenario and controller), with
zero steps to take.

Examples
--------
>>> from magguide.sim.warm import warm
>>> sorted(warm(["digital"]))
['digital']
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np

from .layout import EVENT_CAPACITY, ChunkInputs, KernelModel, KernelState, KernelWork

KERNELS = ("digital", "continuous")
"""The step kernels: sampled and continuous controller."""


def _arrays() -> tuple[KernelModel, KernelState, KernelWork, ChunkInputs, np.ndarray]:
    """Arguments of the engine's types (float64 and int64, C order) and zero steps."""
    f1, f2, f3 = np.zeros(1), np.zeros((1, 1)), np.zeros((0, 3, 1))
    i1, i2 = np.zeros(1, dtype=np.int64), np.zeros((1, 1), dtype=np.int64)
    model = KernelModel(f2, f2, i2, f1, f2, i1, f2, f2, f2, f2, i1, f2, f2, i1)
    state = KernelState(f1, f1, f1, f1, i1, i1, f2, np.zeros((EVENT_CAPACITY, 4), np.int64))
    work = KernelWork(f2, f1, f1, f1, f2, f1, f1)
    grid = np.zeros(11, dtype=np.int64)
    grid[3] = grid[4] = 1  # one step per sample and per output row; no steps, not final
    return model, state, work, ChunkInputs(grid, f3, f3, f3, f2, False, f2), f2


def warm(kernels: Sequence[str] = KERNELS) -> dict[str, float]:
    """Compile (or load from the cache) the named kernels; return the seconds each took."""
    from . import _kernels

    out = {}
    for name in kernels:
        if name not in KERNELS:
            raise ValueError(f"kernel {name!r}: must be one of {', '.join(KERNELS)}")
        t0 = time.perf_counter()
        getattr(_kernels, f"run_chunk_{name}")(*_arrays())
        out[name] = time.perf_counter() - t0
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: the kernels to compile (both by default); prints their times."""
    names = list(sys.argv[1:] if argv is None else argv) or list(KERNELS)
    for name, seconds in warm(names).items():
        print(f"{name} kernel ready in {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
