"""The fault detector's exact bounded mismatch fit against the scipy fit it replaced, on every
diagnosis window of ``mppidock eval`` campaigns (docs/faults.md, "Cost").

Each window is diagnosed twice: as the detector does (the exact box-constrained least
squares, mppidock.faults.boxlsq) and with scipy's ``lsq_linear`` (TRF) in its place (the
detector before). The campaign runs on the first; the script counts the windows, those
where the bounded fit was solved (beyond numpy's unbounded one), and those whose
diagnosis differs: the hypothesis, its thrusters, or (for any but the mismatch, whose
numbers never reach a decision) its parameter, share explained and thrust missing.
Episodes are then the same as before exactly when none differs.

    PYTHONPATH=src python benchmarks/detector_equality.py EVAL_ARGS...

e.g. ``--config realistic --episodes 5 --seed 1 --workers 1 --quiet --out /tmp/x``
(``--workers 1``: the serial executor, in this process, where the patch applies).
"""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

from scipy.optimize import lsq_linear

from mppidock.cli import main as cli_main
from mppidock.faults import detect

counts = {"windows": 0, "bounded": 0, "box_solved": 0, "differ": 0}
examples: list = []
_diagnose = detect.ThrusterFaultDetector.diagnose
_box = detect.box_lsq


def _former_left(self, X, A):
    coef = lsq_linear(A, X.ravel(), bounds=(-detect._MISMATCH_LIM, detect._MISMATCH_LIM)).x
    return float(coef[0]), X - (A @ coef).reshape(X.shape[0], 3)


def _counted_box(*a):
    counts["box_solved"] += 1
    return _box(*a)


def _checked(self, R, F, Dn):
    left = self._mismatch_left
    calls = []

    def _spy(*a):
        calls.append(1)
        return left(*a)

    self._mismatch_left = _spy
    try:
        got = _diagnose(self, R, F, Dn)
    finally:
        del self._mismatch_left
    self._mismatch_left = types.MethodType(_former_left, self)
    try:
        want = _diagnose(self, R, F, Dn)
    finally:
        del self._mismatch_left
    counts["windows"] += 1
    counts["bounded"] += bool(calls)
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
    detect.box_lsq = _counted_box
    rc = cli_main(["eval", *argv])
    print(f"windows diagnosed: {counts['windows']}, with the bounded fit: {counts['bounded']}"
          f" (box-constrained solves, the unbounded fit out of bounds: "
          f"{counts['box_solved']}), diagnoses that differ from scipy's fit: "
          f"{counts['differ']}")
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
