"""Start-up cost: the commands that compute nothing import nothing heavy.

``mppidock config`` and ``mppidock --help`` print text; importing numba (0.5-1 s, and the
kernels' cache), scikit-learn (DBSCAN, ~1 s) or matplotlib for them made each take ~2 s
(issue 17). Checked in a fresh interpreter, by the modules it ends up holding.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = ("numba", "sklearn", "matplotlib", "pybullet", "torch")


@pytest.mark.parametrize("argv", [["config"], ["--help"], ["config", "--config", "paper"]])
def test_text_commands_import_no_heavy_module(argv):
    code = (
        "import sys\n"
        "from mppidock.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as e:\n"
        "    rc = e.code\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "print('HEAVY', heavy, 'RC', rc, file=sys.stderr)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}, timeout=120)
    line = [ln for ln in out.stderr.splitlines() if ln.startswith("HEAVY")]
    assert line, out.stderr
    assert line[-1] == "HEAVY [] RC 0", line[-1]


def test_wrap_angle_jit_is_still_importable_and_compiled():
    # world.frames makes its compiled wrap_angle on first use (no numba at import).
    from mppidock.world import frames

    f = frames.wrap_angle_jit
    assert f is frames.wrap_angle_jit  # made once
    assert hasattr(f, "py_func")  # a numba dispatcher
    assert f(3.5) == float(frames.wrap_angle(3.5))
    with pytest.raises(AttributeError):
        frames.no_such_name  # noqa: B018


def test_the_default_controller_does_not_import_scipy_signal():
    # scipy.signal pulls in scipy.stats: 0.9-1.2 s of every run's start-up (issue 17)
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from mppidock.config import CostConfig, DockConfig, MPPIConfig, VesselParams\n"
        "from mppidock.control.mppi import MPPIController\n"
        "c = MPPIController(VesselParams(), MPPIConfig(), CostConfig(), DockConfig(),\n"
        "                   np.random.default_rng(0))\n"
        "assert c._sg is not None\n"
        "print('LOADED', [m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}, timeout=300)
    assert "LOADED []" in out.stdout, out.stdout + out.stderr
