"""A seeded controller gives the same numbers whether numba compiled its kernels in this
process or loaded them from its cache: with the kernel's earlier fastmath flags (and
``x ** 2``), the two differed in the last bits, so an episode depended on the cache state."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = """
import hashlib
import numpy as np
from mppidock.config import CostConfig, DockConfig, MPPIConfig, VesselParams
from mppidock.control.mppi import MPPIController
dock = DockConfig()
digest = hashlib.md5()
for cost in (CostConfig(), CostConfig(formulation="paper")):
    ctl = MPPIController(VesselParams(), MPPIConfig(samples=256, horizon=30), cost, dock,
                         np.random.default_rng(3), n_rollouts_kept=4)
    # In front of the port wall end, moving in: stage, hold, clearance and observer all act.
    x = np.array([dock.x - 2.6, dock.y + 1.5, -0.5, 0.3, 0.02, 0.01])
    for _ in range(8):
        digest.update(ctl.command(x, dock.pose).tobytes())
        digest.update(ctl.last.costs.tobytes() + ctl.last.rollouts.tobytes())
        x = x + np.array([0.02, -0.01, 0.0, 0.0, 0.0, 0.0])
print(digest.hexdigest())
"""


def run(cache_dir: Path) -> str:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


def test_fresh_compile_and_cached_kernel_agree_bit_for_bit(tmp_path):
    fresh = run(tmp_path)  # compiles, and writes the cache
    assert any(tmp_path.rglob("*.nbi")), "the first run wrote no numba cache"
    cached = run(tmp_path)  # loads from it
    assert len(fresh) == 32
    assert cached == fresh
