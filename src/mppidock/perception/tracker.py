"""Detector + tracker in the world frame: :class:`DockPerception`.

The dock does not move, so the state is the constant pose ``x = (cx, cy, theta)`` with a
small random-walk process noise (a Kalman filter with ``F = I``, ``H = I``). Each scan's
detection is a measurement with the detector's covariance; partial readings carry large
variances along what they do not determine, so they update only what they see.

A single scan can be ambiguous (a wall seen alone, or with width == depth an outside corner:
readings 90 or 180 deg apart that explain it equally well). The tracker therefore keeps up to
``track_max_modes`` readings alive, each its own filter (a *mode*; the first is the primary,
the one reported), and on every scan (robust chain):

* associates the scan's readings (primary + alternatives) with the modes by Mahalanobis
  distance (nearest pairs first, inside the gate) and updates those; readings no mode takes
  become new modes;
* then re-scores every mode's pose on the scan with the detector's ray-consistency test
  (``uscore.score_hypothesis``, all returns of the scan): a mode the scan contradicts (returns
  across its open face, or beams through its walls / returns in its open water, see
  ``uscore.contradicted``) collects a strike, one it shows without contradiction a consistent
  scan;
* when the primary has been contradicted ``track_switch_after`` scans in a row, the
  uncontradicted mode with the longest consistent history takes over (the readings the track
  built on ambiguous scans are replaced by what the new scans show); alternatives contradicted
  that long are dropped;
* a reading first seen later than the others (a wall seen edge-on contradicts nothing) is
  checked against remembered earlier scans (*keyframes*, ``track_keyframe_spacing`` apart)
  and not kept when they contradict it; nor is a pose once refuted: the dock does not move;
* of the uncontradicted readings, the one the recent scans favour (it led most of the
  two-wall views that showed it and another and on which one reading led, by a lead that
  grows with the score up to ``LEAD_BEAMS``, ``track_evidence_*``) is the primary; of those
  the scans cannot tell apart, the one whose
  berth is reached by the shortest path from the sensor (:func:`approach_length`, with
  ``track_nearest_hysteresis`` against flip-flopping): heading for it shows the truth
  soonest and costs least when it turns out wrong;
* the detector is told the primary's pose, so that of equally good readings of an ambiguous
  scan it reports the one the track holds as its primary.

Besides, as before: a measurement outside the primary's gate is not fused into it; an
unambiguous reading that disagrees replaces a track built only on ambiguous ones, an
unambiguous full reading replaces a track that never saw a full one, and
``track_reinit_after`` gated-out full readings in a row replace any track (the dock really
moved). The reported ``hypotheses`` are the other live modes until an unambiguous reading
has been fused into the primary.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mppidock.config import DockConfig
from mppidock.perception.approach import approach_length
from mppidock.perception.config import PerceptionConfig
from mppidock.perception.detector import detect_dock, pose_contradicted, prepare_scan
from mppidock.perception.estimate import DockEstimate, entry_point
from mppidock.perception.modes import Mode, add_evidence, sanitize, wrap_scalar
from mppidock.perception.prior import Prior

_DEFAULT = PerceptionConfig()
_MAX_REFUTED = 8  # refuted poses remembered (twice the modes kept alive)
# beams: a reading leads a scan when it scores this much above every other reading shown,
# or less on a scan whose best score is small (track_evidence_lead_ratio): up close a lead of
# one beam is the rounding of the beams to the walls' ends (from one spot above the port
# wall, best score ~730, the side-opening twin led the true reading by one beam on every
# scan), from afar (best score 80-330) it is the true reading's, kept over the views
LEAD_BEAMS = 2.0


class DockPerception:
    """Tracks the berth across scans.

    Parameters
    ----------
    dock : DockConfig
        Nominal dimensions only (its pose is never read).
    config : PerceptionConfig
        Detector and tracker settings.
    prior : (x, y, theta), optional
        The berth wanted, roughly (world [m, m, rad], e.g. from a chart or a dock database):
        with several berths of the nominal shape in view, readings outside its gate (chi2
        3 dof at 0.999 with ``prior_sigma``) are other berths, never tracked, and are
        listed in the estimate's ``berths``. Without a prior the detector's choice stands
        (the most walls, then the best ray-consistency score: in practice the nearer berth).
    prior_sigma : (sigma_pos [m], sigma_theta [rad]), required with ``prior``
    """

    def __init__(self, dock: DockConfig, config: PerceptionConfig = _DEFAULT, *,
                 prior=None, prior_sigma=None) -> None:
        self.dock = dock
        self.config = config
        # [m] readings whose centers lie nearer are rivals (Mode.rival): the footprints overlap
        self._reach = 2.0 * dock.circumradius
        self._q_rate: tuple = (None, None)  # (config, process noise per second) for _q
        self.prior: Prior | None = None
        if prior is not None:
            if prior_sigma is None:
                raise ValueError("prior_sigma must be given with prior: (sigma_pos [m], "
                                 "sigma_theta [rad])")
            sig = np.asarray(prior_sigma, dtype=float).reshape(-1)
            if sig.shape != (2,):
                raise ValueError(f"prior_sigma must be (sigma_pos [m], sigma_theta [rad]), "
                                 f"got {prior_sigma!r}")
            self.prior = Prior(np.asarray(prior, dtype=float), float(sig[0]), float(sig[1]))
        elif prior_sigma is not None:
            raise ValueError("prior_sigma given without prior")
        self.reset()

    def reset(self) -> None:
        """Forget the track."""
        self._modes: list[Mode] = []  # [0] is the primary
        # poses of readings the scans refuted (dropped after track_switch_after contradicting
        # scans): the dock does not move, so an ambiguous scan does not bring them back once
        # the view that refuted them is lost (that made the track flip between two readings)
        self._refuted: list[np.ndarray] = []
        self._keyframes: list = []  # ScanContexts of earlier scans, oldest first
        self._t_p = 0.0  # time the covariances were propagated to
        self._rejects = 0  # consecutive gated-out full measurements
        self._missed = False  # the latest scan did not update the primary
        self.last_measurement: DockEstimate = DockEstimate.none()
        # other berths the last scan showed outside the prior (DockEstimate.berths)
        self.berths: tuple = ()
        # (sigma [m], stamp [s]) of the range noise measured on the latest scan
        self._noise = (float("nan"), float("nan"))

    # ---------------------------------------------------------------- public
    @property
    def has_track(self) -> bool:
        return bool(self._modes)

    @property
    def modes(self) -> tuple[tuple[np.ndarray, float, int, int], ...]:
        """The live readings ``(center (2,), theta, consistent scans, strikes)``, the primary
        first (for inspection and tests)."""
        return tuple((m.x[:2].copy(), float(m.x[2]), m.consistent, m.strikes)
                     for m in self._modes)

    def update(self, scan) -> DockEstimate:
        """Detect the dock in ``scan`` and fuse it; returns the tracked estimate at
        ``scan.stamp`` (the last one, marked stale, when the scan shows no dock).

        Raises
        ------
        TypeError
            ``scan`` is not a :class:`~mppidock.sensors.lidar.Scan`-like object (``ranges``,
            ``angles``, ``pose``, ``stamp``).
        ValueError
            On a scan with mismatched shapes (see :func:`detect_dock`).
        """
        if not all(hasattr(scan, a) for a in ("ranges", "angles", "pose", "stamp")):
            raise TypeError(f"scan must be a mppidock.sensors.lidar.Scan, got "
                            f"{type(scan).__name__}")
        cfg = self.config
        ctx = prepare_scan(scan, cfg) if cfg.method == "robust" else None
        prefer = self._modes[0].x.copy() if self._modes else None
        meas = detect_dock(scan, self.dock, cfg, prefer=prefer, prepared=ctx, prior=self.prior)
        if self.prior is not None and meas.hypotheses:
            # alternatives outside the prior are other berths, not readings of this one
            keep = tuple((c, th) for c, th in meas.hypotheses if self.prior.admits(c, th))
            if len(keep) != len(meas.hypotheses):
                meas = dataclasses.replace(meas, hypotheses=keep)
        self.berths = meas.berths
        self.last_measurement = meas
        self._noise = (meas.noise_sigma, meas.noise_stamp)
        t = float(scan.stamp)
        if not math.isfinite(t):
            t = self._t_p
        if not self._modes:
            if meas.status == "none":
                self._missed = True
                return self._output(t)
            self._init(meas, t)
        else:
            self._propagate(t)
            if meas.status == "none":
                self._missed = True
            else:
                self._fuse(meas, t)
        if ctx is not None and self._modes:
            # after the update: a pose the scan has just refined is judged as refined
            self._rescore(ctx)
            origin = np.asarray(scan.pose, dtype=float)[:2]
            self._switch_and_prune(origin)
            if self._modes:
                self._prefer_nearest(origin)
        if ctx is not None:
            self._remember(ctx)
        return self._output(t)

    def predict(self, t: float) -> DockEstimate:
        """The tracked estimate at time ``t`` [s] without a new scan (``age_s`` and the
        covariance grow; the track itself is not changed)."""
        return self._output(float(t))

    # ---------------------------------------------------------------- internals
    def _q(self, dt: float) -> np.ndarray:
        c = self.config
        if self._q_rate[0] is not c:  # the process noise per second, made once per config
            self._q_rate = (c, np.diag([c.track_q_pos ** 2, c.track_q_pos ** 2,
                                        c.track_q_theta ** 2]))
        return self._q_rate[1] * dt

    def _propagate(self, t: float) -> None:
        q = self._q(max(0.0, t - self._t_p))
        for m in self._modes:
            m.p = m.p + q
        self._t_p = max(self._t_p, t)

    def _new_mode(self, center, theta: float, meas: DockEstimate, t: float,
                  unambiguous: bool, r: np.ndarray) -> Mode:
        """A mode at ``(center, theta)`` from ``meas``; ``r`` its sanitized covariance."""
        return Mode(x=np.array([center[0], center[1], theta], dtype=float),
                     p=r.copy(), last=meas, t_update=t,
                     full=meas.status == "full", confirmed=unambiguous)

    def _init(self, meas: DockEstimate, t: float) -> None:
        """Start over from ``meas``: its primary reading is the primary mode, its
        alternatives the other modes."""
        unambiguous = len(meas.hypotheses) == 0
        r = sanitize(meas.covariance)
        self._modes = [self._new_mode(meas.center, meas.theta, meas, t, unambiguous, r)]
        if unambiguous:  # an unambiguous reading overrules what was refuted before
            self._refuted = [x for x in self._refuted if not self._modes[0].same_pose(x)]
        for c, th in meas.hypotheses:
            if len(self._modes) >= self.config.track_max_modes:
                break
            m = self._new_mode(c, float(th), meas, t, False, r)
            if not self._is_refuted(m):
                self._modes.append(m)
        if not unambiguous and len(self._modes) > 1 and self._is_refuted(self._modes[0]):
            del self._modes[0]  # an ambiguous primary earlier views rule out
        self._t_p = t
        self._rejects = 0
        self._missed = False

    def _rescore(self, ctx) -> None:
        """Score every mode's pose on this scan: strikes for contradicted ones, a consistent
        scan for those it shows (enough predicted returns) without contradicting."""
        cfg = self.config
        shown = []  # (mode, score) of the modes shown without contradiction
        for m in self._modes:
            no, h = pose_contradicted(ctx, m.x[:2], float(m.x[2]), self.dock, cfg)
            if no:
                m.strikes += 1
                m.refuting = m.refuting + 1 if h.support >= cfg.min_support else 0
            else:
                m.refuting = 0
                if h.support >= cfg.min_support:
                    m.strikes = 0
                    m.consistent += 1
                    if int(np.count_nonzero(h.wall_support >= cfg.min_support // 2)) >= 2:
                        shown.append((m, float(h.score)))
        if len(shown) > 1:  # the evidence between rival readings (see _prefer_nearest)
            add_evidence(shown, self._lead, math.exp(-1.0 / cfg.track_evidence_scans),
                         self._reach)

    def _lead(self, best: float) -> float:
        """Beams by which a reading must score above every other one shown to lead a scan
        whose best score is ``best``: ``track_evidence_lead_ratio`` of it, at least one beam
        and at most ``LEAD_BEAMS``."""
        return min(LEAD_BEAMS, max(1.0, self.config.track_evidence_lead_ratio * best))

    def _fuse(self, meas: DockEstimate, t: float) -> None:
        """Associate the readings with the modes and update them (or re-start the track
        from ``meas``)."""
        cfg = self.config
        r = sanitize(meas.covariance)
        readings = ((np.asarray(meas.center, float), float(meas.theta)),) + tuple(
            (np.asarray(c, float), float(th)) for c, th in meas.hypotheses)
        pairs = []
        s_inv = [np.linalg.inv(m.p + r) for m in self._modes]
        for i, (c, th) in enumerate(readings):
            for j, m in enumerate(self._modes):
                y = np.array([c[0] - m.x[0], c[1] - m.x[1], wrap_scalar(float(th - m.x[2]))])
                d2 = float(y @ s_inv[j] @ y)
                if d2 <= cfg.track_gate_chi2:
                    pairs.append((d2, i, j, y))
        pairs.sort(key=lambda q: (q[0], q[1], q[2]))
        taken_r: dict[int, int] = {}
        taken_m: set[int] = set()
        for _d2, i, j, y in pairs:
            if i in taken_r or j in taken_m:
                continue
            taken_r[i] = j
            taken_m.add(j)
            # the primary reading of a scan without alternatives is unambiguous
            self._modes[j].correct(y, s_inv[j], meas, t, i == 0 and len(readings) == 1)
        unambiguous = len(readings) == 1
        if 0 in taken_m:
            self._rejects = 0
            self._missed = False
        else:
            # outside the primary's gate
            prim = self._modes[0]
            full = meas.status == "full"
            if unambiguous and (not prim.confirmed or (full and not prim.full)):
                # an unambiguous reading beats a track built on ambiguous ones, and a full
                # view beats a track built on partial views
                self._init(meas, t)
                return
            if full:
                self._rejects += 1
                if self._rejects >= cfg.track_reinit_after:
                    self._init(meas, t)
                    return
            self._missed = True
        # readings no mode took become modes (robust chain: they can be re-scored)
        if cfg.method == "robust":
            for i, (c, th) in enumerate(readings):
                if i not in taken_r:
                    m = self._new_mode(c, th, meas, t, i == 0 and unambiguous, r)
                    if m.confirmed or not self._is_refuted(m):
                        self._modes.append(m)

    def _switch_and_prune(self, origin: np.ndarray) -> None:
        cfg = self.config
        prim = self._modes[0]
        if prim.strikes >= cfg.track_switch_after:
            # the scans keep contradicting the primary: of the uncontradicted alternatives
            # the one whose berth is nearest takes over (as in _prefer_nearest; ties, or no
            # sensor position: the longest consistent history, then the freshest update)
            cands = [m for m in self._modes[1:] if m.strikes == 0]
            if cands:
                seen = [m for m in cands if m.consistent > 0]
                if seen and np.all(np.isfinite(origin)):
                    length = {id(m): self._approach(m, origin) for m in seen}
                    near = min(length.values())
                    cands = [m for m in seen if length[id(m)] <= near + 1e-6]
                self._promote(max(cands, key=lambda m: (m.consistent, m.t_update)))
                self._rejects = 0
            elif prim.refuting >= cfg.track_switch_after:
                # the scans see what the primary was read from and keep ruling it out, and no
                # reading held stands: there is no berth there (docs/perception.md,
                # "Ambiguous views and the tracker"); the next reading alive, or none
                self._refute(prim)
                self._modes.pop(0)
                if not self._modes:
                    return
                self._promote(min(self._modes, key=lambda m: (m.strikes, -m.consistent)))
        # drop alternatives contradicted as long, and duplicates of better modes
        keep = [self._modes[0]]
        for m in self._modes[1:]:
            if m.strikes >= cfg.track_switch_after:
                self._refute(m)
                continue
            if any(m.same(k) for k in keep):
                continue
            keep.append(m)
        rest = sorted(keep[1:], key=lambda m: (-m.consistent, m.strikes))
        self._modes = [keep[0]] + rest[:max(0, cfg.track_max_modes - 1)]

    def _approach(self, m: Mode, origin: np.ndarray) -> float:
        return approach_length(origin, m.x[:2], float(m.x[2]), self.dock,
                               self.config.track_approach_margin)

    def _is_refuted(self, m: Mode) -> bool:
        """Whether ``m``'s pose was refuted before, or earlier views contradict it (then it
        is remembered as refuted)."""
        if any(m.same_pose(x) for x in self._refuted):
            return True
        cfg = self.config
        for kf in self._keyframes:
            if pose_contradicted(kf, m.x[:2], float(m.x[2]), self.dock, cfg)[0]:
                self._refute(m)
                return True
        return False

    def _refute(self, m: Mode) -> None:
        """Remember ``m``'s pose as refuted (the newest ``_MAX_REFUTED`` are kept)."""
        if not any(m.same_pose(x) for x in self._refuted):
            self._refuted.append(m.x.copy())
            del self._refuted[:-_MAX_REFUTED]

    def _promote(self, m: Mode) -> None:
        """Make the live mode ``m`` the primary."""
        self._modes.remove(m)
        self._modes.insert(0, m)
        self._missed = m.t_update < self._t_p

    def _remember(self, ctx) -> None:
        """Keep ``ctx`` as a keyframe when the sensor has moved far enough since the last."""
        cfg = self.config
        if self._keyframes and float(np.hypot(*(ctx.pts.origin - self._keyframes[-1].pts.origin))
                                     ) < cfg.track_keyframe_spacing:
            return
        self._keyframes.append(ctx)
        del self._keyframes[:-cfg.track_keyframes]

    def _prefer_nearest(self, origin: np.ndarray) -> None:
        """Of the uncontradicted readings, make the one the recent scans favour the
        primary (:meth:`_favoured`); when they favour none and the track is ambiguous, the
        one with the shortest approach from ``origin`` (by a margin: hysteresis)."""
        prim = self._modes[0]
        if prim.strikes or len(self._modes) < 2 or not np.all(np.isfinite(origin)):
            return
        # only a rival reading of the primary's structure (the berth elsewhere is not
        # preferred for scoring more beams from nearer, nor for a shorter approach)
        cands = [m for m in self._modes[1:] if m.strikes == 0 and m.consistent > 0
                 and m.rival(prim, self._reach)]
        better = [m for m in cands if self._favoured(m)]
        if better:  # the scans tell the readings apart (even one fused unambiguously)
            self._promote(max(better, key=lambda m: m.top / m.compared))
            return
        if prim.confirmed or self._favoured(prim) or not cands:
            return  # an unambiguous reading was fused into it, or the scans favour it
        length, best = min((self._approach(m, origin), i) for i, m in enumerate(cands))
        if length < self._approach(prim, origin) - self.config.track_nearest_hysteresis:
            self._promote(cands[best])

    def _favoured(self, m: Mode) -> bool:
        """Whether the recent scans favour ``m`` over its rivals (:meth:`Mode.rival`): it
        scored highest on ``track_evidence_share`` of the (faded) scans that compared it
        with another, over at least ``track_evidence_min`` (faded) such scans."""
        cfg = self.config
        return m.compared >= cfg.track_evidence_min and m.top >= cfg.track_evidence_share * \
            m.compared

    def _output(self, t: float) -> DockEstimate:
        if not self._modes:
            nan2 = np.full(2, np.nan)
            return DockEstimate(status="none", center=nan2, theta=float("nan"),
                                entry=nan2.copy(), stamp=t, stale=self._missed,
                                berths=self.berths, noise_sigma=self._noise[0],
                                noise_stamp=self._noise[1])
        m = self._modes[0]
        last = m.last
        age = max(0.0, t - m.t_update)
        p = m.p + self._q(max(0.0, t - self._t_p))
        center = m.x[:2].copy()
        theta = float(m.x[2])
        stale = self._missed or age > self.config.track_stale_after_s
        quality = float(last.quality * math.exp(-age / self.config.track_quality_decay_s))
        others = () if m.confirmed else tuple(
            (a.x[:2].copy(), float(a.x[2])) for a in self._modes[1:])
        # the last (checked) measurement's walls, the mode's (3,) state and (3, 3) covariance
        return DockEstimate.unchecked(
            status="full" if m.full else "partial", center=center, theta=theta,
            entry=entry_point(center, theta, self.dock.entry_offset), walls=last.walls,
            wall_normals=last.wall_normals, wall_labels=last.wall_labels,
            inliers=last.inliers, covariance=p, quality=quality, stamp=m.t_update,
            stale=stale, age_s=age, hypotheses=others, berths=self.berths,
            noise_sigma=self._noise[0], noise_stamp=self._noise[1])


__all__ = ["DockPerception", "approach_length"]
