"""The kernels compiled ahead by magguide.sim.warm are the ones a simulation then uses."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
from magguide.sim import _kernels
from magguide.sim.simulation import simulate
simulate("wall-impact", duration=0.01)
simulate("wall-impact", controller="continuous", duration=0.01)
for f in (_kernels.run_chunk_digital, _kernels.run_chunk_continuous):
    print(sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))
"""


def test_warm_compiles_the_signatures_the_engine_calls(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    warm = subprocess.run(
        [sys.executable, "-m", "magguide.sim.warm"], env=env, capture_output=True, text=True
    )
    assert warm.returncode == 0, warm.stderr
    assert "digital kernel ready" in warm.stdout and "continuous kernel ready" in warm.stdout
    run = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    # each kernel loaded from the cache the warm-up wrote, none compiled again
    assert run.stdout.split() == ["1", "0", "1", "0"]
