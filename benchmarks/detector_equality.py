"""The fault detector's exact bounded mismatch fit against the scipy fit it replaced, on every
diagnosis window of ``mppidock eval`` campaigns (docs/faults.md, "Cost").

Each window is diagnosed twice: as the detector does (its fits from one QR and the exact
box-constrained least squares, mppidock.faults.boxlsq.mismatch_fits) and with the former
fits in their place (numpy's ``lstsq`` for the two unbounded ones, scipy's ``lsq_linear``,
TRF, for the bounded one). The campaign runs on the first; the script counts the windows
and those whose diagnosis differs: the hypothesis, its thrusters, or (for any but the
mismatch, whose numbers never reach a decision) its parameter, share explained and thrust
missing. Episodes are then the same as before exactly when none differs.

    PYTHONPATH=src python benchmarks/detector_equality.py EVAL_ARGS...

e.g. ``--config realistic --episodes 5 --seed 1 --workers 1 --quiet --out runs/eq``
(``--workers 1``: the serial executor, in this process, where the patch applies).
"""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear

from mppidock.cli import main as cli_main
from mppidock.faults import detect

counts = {"windows": 0, "differ": 0}
examples: list = []
_diagnose = detect.ThrusterFaultDetector.diagnose


def _former_left(self, X, A):
    """scipy's TRF for the bounded mismatch fit (the detector before)."""
    coef = lsq_linear(A, X.ravel(), bounds=(-detect._MISMATCH_LIM, detect._MISMATCH_LIM)).x
    return float(coef[0]), X - (A @ coef).reshape(X.shape[0], 3)


def _former_fits(self, X, A):
    """numpy's least squares for the two unbounded fits and TRF for the bounded one."""
    b = X.ravel()
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = b - A @ coef
    c2, *_ = np.linalg.lstsq(np.column_stack([A[:, 0], A[:, 1]]), b, rcond=None)
    alpha, left = _former_left(self, X, A)
    return float(r @ r) * (1.0 - 1e-9), c2, alpha, left


def _checked(self, R, F, Dn):
    got = _diagnose(self, R, F, Dn)
    self._mismatch_left = types.MethodType(_former_left, self)
    self._window_fits = types.MethodType(_former_fits, self)
    try:
        want = _diagnose(self, R, F, Dn)
    finally:
        del self._mismatch_left, self._window_fits
    counts["windows"] += 1
    same = (got is None) == (want is None)
    if same and got is not None:
        same = got[:2] == want[:2] and (got[0] == "mismatch" or got[2:] == want[2:])
    if not same:
        counts["differ"] += 1
        if len(examples) < 10:
            examples.append((got, want))
    return got


def main(argv: list[str]) -> int:
    detect.ThrusterFaultDetector.diagnose = _checked
    rc = cli_main(["eval", *argv])
    print(f"windows diagnosed: {counts['windows']}, diagnoses that differ from the former "
          f"fits': {counts['differ']}")
    for got, want in examples:
        print("  exact:", got, " scipy:", want)
    # an episode that failed (an error inside) is a failed check, not a pass
    out = Path(argv[argv.index("--out") + 1]) / "episodes.jsonl" if "--out" in argv else None
    errors = 0
    if out is not None and out.is_file():
        errors = sum(1 for line in out.read_text().splitlines()
                     if not json.loads(line).get("metrics"))
    print(f"episodes that failed: {errors}")
    return rc if counts["differ"] == 0 and errors == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
