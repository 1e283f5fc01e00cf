"""Tracked drives past wrong-size U shapes (no berth in range): how often the tracker ends a
drive with a dock reading, and with one that lists no alternative (docs/perception.md, "A U
of another size over a drive").

Usage: python benchmarks/shape_drives.py [--drives 80] [--seed 11]

Each drive: one of ``no_dock_shapes``' four wrong-size Us (width or depth off by >= 1.5 m
from the nominal 4 x 4 m berth; ``benchmarks/harbour_scans.py``) anywhere within +-100 m at
any yaw, 25-40 scans at 5 Hz along an arc 5-20 m from its center at 1 m/s turning toward its
open face (as the ``--tracked`` drives of ``perception_accuracy.py``), the default sensor,
every pose clear of the walls and the last one seeing >= 2 x 20 returns. The drive's scans
go through ``DockPerception`` (the tracker) configured for the nominal berth; the last scan
also through ``detect_dock`` alone. Printed per shape: drives, % ending with a reading, %
ending with one listing no alternative, % holding a reading / a confirmed one at any
scan, % of last scans the detector alone reads, % of scans with a confirmed reading; then
the drives ending with a reading by the most walls of the U seen (>= 20 beams) in one
scan. Deterministic for a seed; prints, asserts nothing.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import harbour_scans as hs  # noqa: E402
import perception_accuracy as pa  # noqa: E402

from mppidock.config import DockConfig  # noqa: E402
from mppidock.perception import DockPerception, PerceptionConfig, detect_dock  # noqa: E402

SHAPES = ("U_2.5x4", "U_7x4", "U_4x8", "U_2.5x8")
NO_OBSTACLES = np.zeros((0, 3))
COUNTS = ("n", "end_any", "end_conf", "ever_any", "ever_conf", "last_single", "conf_scans",
          "scans")


def _drive(rng: np.random.Generator, shape: str):
    """A U of ``shape`` and the sensor poses of one drive past it (drawn until the poses are
    clear of its walls and the last one sees it)."""
    while True:
        spose = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-math.pi, math.pi)])
        segs = hs._shape_edges(shape, spose)
        k_n = int(rng.integers(25, 41))
        r0, b0 = rng.uniform(5.0, 20.0), rng.uniform(-math.pi, math.pi)
        turn = -1.0 if b0 > 0 else 1.0
        w = turn / r0  # rad per metre: 1 m/s along the arc, 0.2 s between scans
        poses = [hs.to_world(spose, (r0 * math.cos(b0 + w * 0.2 * k),
                                     r0 * math.sin(b0 + w * 0.2 * k),
                                     b0 + w * 0.2 * k + turn * math.pi / 2
                                     + rng.normal(0, 0.1))) for k in range(k_n)]
        if not all(hs._clear(p, segs, NO_OBSTACLES) for p in poses):
            continue
        if np.isfinite(hs.cast(poses[-1], segs, NO_OBSTACLES)).sum() < 2 * hs.IN_VIEW_BEAMS:
            continue
        return segs, poses


def _walls_in_view(pose, segs, true) -> int:
    """Walls of the U (4 edges each) that are the first hit of >= IN_VIEW_BEAMS beams."""
    n = 0
    for wall in range(3):
        alone = hs.cast(pose, segs[4 * wall:4 * wall + 4], NO_OBSTACLES)
        with np.errstate(invalid="ignore"):
            first = np.isfinite(true) & (np.abs(alone - true) < 1e-9)
        n += int(first.sum() >= hs.IN_VIEW_BEAMS)
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drives", type=int, default=80, help="drives, the four shapes in turn")
    ap.add_argument("--seed", type=int, default=11, help="campaign seed")
    args = ap.parse_args()
    if args.drives < 1 or args.seed < 0:
        ap.error(f"--drives must be >= 1 and --seed >= 0, got {args.drives}, {args.seed}")
    nominal = pa.nominal_only(DockConfig())
    cfg = PerceptionConfig()
    res = {s: dict.fromkeys(COUNTS, 0) for s in SHAPES}
    ends = []  # (most walls in view, alternatives) of drives ending with a reading
    for i in range(args.drives):
        rng = np.random.default_rng(np.random.SeedSequence([args.seed, 77, i]))
        shape = SHAPES[i % len(SHAPES)]
        segs, poses = _drive(rng, shape)
        per = DockPerception(nominal, cfg)
        r = res[shape]
        r["n"] += 1
        ever_any = ever_conf = False
        most = 0
        for k, pose in enumerate(poses):
            true = hs.cast(pose, segs, NO_OBSTACLES)
            most = max(most, _walls_in_view(pose, segs, true))
            scan = pa._scan_obj(hs.noisy(true, hs.Sensor(), rng), pose, 0.2 * k)
            est = per.update(scan)
            r["scans"] += 1
            if est.status != "none":
                ever_any = True
                if not est.hypotheses:
                    ever_conf = True
                    r["conf_scans"] += 1
        single = detect_dock(scan, nominal, cfg)
        r["end_any"] += est.status != "none"
        r["end_conf"] += est.status != "none" and not est.hypotheses
        r["ever_any"] += ever_any
        r["ever_conf"] += ever_conf
        r["last_single"] += single.status != "none"
        if est.status != "none":
            ends.append((most, len(est.hypotheses)))
        if (i + 1) % 20 == 0:
            print(f"  {i + 1}/{args.drives} drives", file=sys.stderr, flush=True)
    print(f"{'shape':<9s} {'drives':>6s} {'end any%':>8s} {'end conf%':>9s} {'ever any%':>9s} "
          f"{'ever conf%':>10s} {'last scan any%':>14s} {'conf scans%':>11s}")
    tot = dict.fromkeys(COUNTS, 0)
    for s in (*SHAPES, "all"):
        r = res[s] if s != "all" else tot
        if s != "all":
            for k in tot:
                tot[k] += r[k]
        m = max(r["n"], 1)
        print(f"{s:<9s} {r['n']:>6d} {100 * r['end_any'] / m:>8.1f} "
              f"{100 * r['end_conf'] / m:>9.1f} {100 * r['ever_any'] / m:>9.1f} "
              f"{100 * r['ever_conf'] / m:>10.1f} {100 * r['last_single'] / m:>14.1f} "
              f"{100 * r['conf_scans'] / max(r['scans'], 1):>11.2f}")
    print(f"drives ending with a reading: {len(ends)} of {args.drives}; with no alternative "
          f"listed: {sum(a == 0 for _, a in ends)}")
    for mw in range(4):
        sub = [a for w, a in ends if w == mw]
        if sub:
            print(f"  most walls of the U in view (>= {hs.IN_VIEW_BEAMS} beams) in one scan = "
                  f"{mw}: {len(sub)} drives, {sum(a == 0 for a in sub)} with no alternative")


if __name__ == "__main__":
    main()
