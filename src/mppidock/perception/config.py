"""Perception settings: one frozen dataclass, validated at construction.

Every constant carries its unit and where it comes from:

paper
    Vijayakumar et al., section "Lidar Scan Processing" (DBSCAN, GMM(3), RANSAC ``y = mx + c``,
    centroid, entry point). The paper publishes no numeric values for its DBSCAN / RANSAC
    settings; where it is silent, ``paper`` settings use scikit-learn's defaults.
sensor
    The paper's simulated LiDAR (docs/perception.md, "The sensor"): range noise sigma
    0.1 m, 0.1 deg beams, 50 m.
chosen
    Picked here for the ``robust`` chain and checked by ``benchmarks/perception_accuracy.py``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

METHODS = ("robust", "paper")


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def _positive(name: str, value, allow_zero: bool = False) -> None:
    v = _finite(name, value)
    if v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")


def _integer(name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _fraction(name: str, value, allow_zero: bool = True) -> None:
    v = _finite(name, value)
    if v > 1 or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be in {'[0' if allow_zero else '(0'}, 1], got {value!r}")


@dataclass(frozen=True)
class PerceptionConfig:
    """Dock detection and tracking settings (``method`` picks the chain).

    ``"robust"`` (default): range filter -> voxel grid -> DBSCAN -> size-aware cluster merge ->
    sequential normal-form RANSAC with a total-least-squares refit -> U hypotheses from the
    nominal geometry -> ray-consistency scoring -> center by weighted least squares.
    ``"paper"``: the published chain (DBSCAN -> centroid, GMM(3), ``y = mx + c`` RANSAC, mean
    arctan of the parallel walls' slopes).
    """

    method: str = "robust"  # "robust" or "paper"
    # --- point cloud (paper "Point Cloud Generation") ---
    max_range: float = 50.0  # m, d_max: returns beyond are dropped (paper; sensor range)
    min_range: float = 0.05  # m, returns closer are dropped (chosen: hull self-returns)
    min_points: int = 10  # returns needed to try a detection at all (chosen)
    # --- clustering (paper "Clustering and Dock Identification") ---
    voxel_size: float = 0.2  # m, grid the points are merged on before DBSCAN (chosen: 2 sigma)
    dbscan_eps: float = 0.5  # m, DBSCAN neighbourhood (sklearn default; paper gives none)
    dbscan_min_samples: int = 3  # voxels within eps to be a core point (chosen: sparse walls)
    merge_margin: float = 0.6  # m, slack on the dock diagonal when merging clusters (chosen)
    max_candidates: int = 6  # merged clusters examined per scan, largest first (chosen)
    min_group_spread: float = 1.5  # m, smaller groups cannot show enough of a dock (chosen)
    max_fit_points: int = 700  # denser groups are thinned (every k-th beam) for fits (chosen)
    max_score_beams: int = 900  # beyond this many returns, every k-th beam is scored (chosen)
    # --- line fits (normal form n.p = d) ---
    ransac_hypotheses: int = 160  # line hypotheses per extracted line (chosen)
    ransac_score_points: int = 200  # points a hypothesis is scored on (subsample, chosen)
    ransac_threshold: float = 0.25  # m, inlier band half-width (chosen: 2.5 sigma_range)
    ransac_min_pair: float = 0.3  # m, least spacing of a hypothesis' two points (chosen)
    ransac_seed: int = 20250117  # fixed seed of the internal generator (determinism)
    max_lines: int = 5  # walls extracted per candidate (chosen: 3 walls + 2 spare)
    line_min_inliers: int = 8  # points a wall fit needs (chosen; grazing walls have few)
    line_min_length: float = 0.6  # m, shortest accepted wall segment (chosen)
    line_max_gap: float = 1.0  # m, a wider gap along a line splits it (chosen: grazing beams)
    corner_exclusion: float = 0.3  # m, returns this near a corner are left out of refits
    tls_sigma_floor: float = 0.02  # m, floor on a fit's residual sigma in the weights (chosen)
    # -, inflation of the TLS heading variance in the reported covariance (calibrated on the
    # benchmark sweep: uninflated, only 78% of heading errors fell within 2 sigma)
    theta_var_scale: float = 2.5  # -
    # --- U identification (nominal dims come from DockConfig) ---
    # rad, walls this close in direction are parallel (or perpendicular); widened to 3 sigma
    # of the fitted directions for short walls, at most 2.5 x
    parallel_tol: float = math.radians(10.0)  # rad
    width_tol: float = 0.4  # m, |separation - width| allowed for a side pair (chosen)
    length_tol: float = 0.6  # m, a wall may be this much longer than nominal (chosen)
    single_wall_min_length: float = 3.0  # m, a wall seen alone must show 3/4 of 4 m (chosen)
    # walls of the U a reading must have fitted to be reported (1, 2 or 3). A reading with
    # fewer (e.g. one wall of the berth's length seen from outside, which a wrong-size U's
    # wall gives just as the berth's does, issue 11) is reported only when it confirms the
    # pose the caller already holds (detect_dock's ``prefer``: the tracker's primary,
    # started from a reading with this many walls); otherwise the scan gives ``none``.
    # 1: every reading is reported. Off (1) by default: with 2 the closed loop lost 4 of 20
    # side starts (they begin their approach on a single-wall reading) and a single scan at
    # 50 % dropout found the berth in 83.5 % of views instead of 98 % (docs/perception.md,
    # "Single-wall readings: `report_min_walls`")
    report_min_walls: int = 1  # walls
    corner_tol: float = 0.8  # m, back wall end to side wall line distance allowed (chosen)
    extent_prior_sigma: float = 0.3  # m, sigma of an along-wall position taken from extents
    # --- ray-consistency scoring of a hypothesis (model U cast along the scan's beams) ---
    score_range_tol: float = 0.3  # m, |measured - predicted| counted as support (3 sigma)
    score_pose_tol: float = 0.08  # m, hypothesis pose slack, divided by |cos incidence|
    score_cos_floor: float = 0.1  # -, floor on |cos incidence| (caps the grazing slack)
    score_end_margin: float = 0.3  # m, see-through within this of a wall end is not counted
    score_contra_weight: float = 2.0  # -, a see-through beam costs this many supports
    # m, the footprint checked for returns grows by this beyond the open face (chosen)
    intrude_margin: float = 0.5  # m
    intrude_tol: float = 0.35  # m, returns this clear of all walls are intruders (3.5 sigma)
    # m, intruders this near the open-face line lie across the entrance ("blocked"; 3 sigma)
    open_face_band: float = 0.3  # m
    score_block_weight: float = 4.0  # -, a blocked return counts this many contradictions
    max_blocked: int = 10  # blocked returns that rule a reading out (chosen: 1/2 min_support)
    min_support: int = 20  # beams that must agree with the accepted hypothesis (chosen)
    # -, contradictions / (support + contradictions) allowed. Measured on the benchmark sweep:
    # true detections <= 0.02 (99th percentile 0.003), dock-like clutter >= 0.17
    max_contra_ratio: float = 0.08  # -
    hypothesis_keep_ratio: float = 0.7  # -, alternatives scoring >= this x best are kept
    # --- long straight structures (quays, piers: longer than any wall of the U) ---
    # m, a structure this far inside the walls' inner faces is in the berth's open water
    # (chosen: 2.5 sigma_range, clear of a quay collinear with the back wall's inner face)
    structure_margin: float = 0.25  # m
    # m, returns of a structure this near the U's outline (outer faces) show it through the
    # berth (chosen: less than the least gap, 1 m, between a side wall and a boat moored
    # beside it in the harbour family, docs/evaluation.md)
    structure_extend: float = 0.9  # m
    # returns of a structure needed near the open water to rule a reading out (chosen)
    structure_min_returns: int = 5  # returns
    # m, an unbroken straight surface along a wall of the U that reaches this far beyond
    # the wall's ends (both together) rules the reading out: a U of another size (issue 11:
    # a U with its width or depth off by 1.5 m or more is not the berth; docs/perception.md,
    # "A wall of the U ends at its corners")
    runon_min: float = 1.5  # m
    # a wall of the U seen through (returns beyond it; missing returns too where no dropout
    # is measured) on this many beams, more than wall_through_ratio of that wall's support
    # + see-through, rules the reading out: the nominal wall reaches past the real one's
    # end (chosen: half min_support; a tenth of the wall's evidence, where a U 1.5 m
    # narrower read on its corner gave 12-30 %; docs/perception.md, "A wall of the U ends
    # at its corners")
    wall_through_min: int = 10  # beams
    wall_through_ratio: float = 0.1  # -
    # --- measured sensor quality (docs/perception.md, "Noise and missing returns") ---
    # m, the range noise sigma the tolerances above are written for (the paper's sensor)
    range_sigma: float = 0.1  # m
    # -, the range noise is measured on every scan (robust spread of the residuals of local
    # line fits); once it exceeds range_sigma by this factor, every range tolerance (inlier
    # band, support band, intruder / open-face bands, corner exclusion) is scaled by
    # measured / range_sigma (chosen: 25 % above, well clear of the estimate's own scatter,
    # ~3 % on a dense scan, so a sensor as configured keeps the tolerances as written)
    noise_adapt_ratio: float = 1.25  # -
    noise_min_samples: int = 50  # local fits needed to trust the measurement (chosen)
    # -, measured dropout (beams without a return between two returns of one surface) below
    # this is taken as none (chosen: isolated misses of a clean scan)
    dropout_floor: float = 0.02  # -
    # beams between two returns of one surface needed to measure the dropout (chosen: a far
    # dock shows ~60 returns; a clean scan has no isolated misses to mistake for dropout)
    dropout_min_samples: int = 15  # beams
    # -, when more than this fraction of the returns is isolated (no return of a similar range
    # within 2 beams: spray, rain), isolated returns are left out as unknown (chosen: clean
    # scans of the benchmark have at most 1 %; a piling 0.2 m across shows 4 beams at 30 m)
    spray_floor: float = 0.02  # -
    # -, a hypothesis' missing returns on predicted walls are excused up to this many times
    # what the measured dropout explains given its support, p / (1 - p) x support
    dropout_excuse: float = 1.5  # -
    # --- tracker (constant pose; the dock is static in the world frame) ---
    track_q_pos: float = 0.01  # m / sqrt(s), process noise of the center (chosen: static)
    track_q_theta: float = math.radians(0.2)  # rad / sqrt(s), process noise of the heading
    track_gate_chi2: float = 16.27  # Mahalanobis^2 gate, chi2(3 dof) at 0.999
    track_reinit_after: int = 3  # consecutive gated-out full detections that re-start the track
    # readings kept alive by the tracker (the primary + alternatives, each re-scored on every
    # scan; chosen: the four headings of a U whose width equals its depth)
    track_max_modes: int = 4  # readings
    # consecutive scans contradicting the tracked reading (see uscore.contradicted) after which
    # an uncontradicted alternative takes over / an alternative is dropped (chosen: 0.6 s at
    # 5 Hz, as track_reinit_after: one or two odd scans do not move the track)
    track_switch_after: int = 3  # scans
    # Of readings the scans cannot tell apart, the primary is the one whose berth the vessel
    # reaches by the shortest path (see tracker.approach_length): its approach shows the
    # truth soonest and costs least if wrong. m, the U's outline grows by this for that path
    # (the hull's half diagonal, 0.56 m, rounded up)
    track_approach_margin: float = 0.6  # m
    # m, another reading takes over only when its path is this much shorter (hysteresis:
    # the choice does not flip back and forth as the vessel moves). Measured on 25 side + 25
    # behind starts (eval seed 0): 1.0 m and 2.0 m gave the same side times, 2.0 m docked
    # behind starts 4 s sooner on average (less switching between the two side readings)
    track_nearest_hysteresis: float = 2.0  # m
    # ... unless the scans tell them apart: a reading that scored highest on
    # track_evidence_share of the scans that showed it and another live reading (at least
    # track_evidence_min of them) is the primary, the scans' weight fading with a time
    # constant of track_evidence_scans such scans (chosen: 5 s at 5 Hz). A single scan
    # leaves a square berth's readings 90 deg apart within a few beams of each other, but
    # the true one is ahead on most scans of a view that shows its open face or wall ends
    # (docs/perception.md, "Ambiguous views and the tracker")
    # (faded count: 5 scans in a row count 1 + k + ... + k^4 = 4.62 with k = exp(-1/25), so
    # 4.5 is "5 scans"; 5.0 needed 6). Scans on which no reading leads (a tie) do not count
    track_evidence_min: float = 4.5  # scans (faded count)
    track_evidence_share: float = 0.8  # -
    track_evidence_scans: float = 25.0  # scans
    # -, a reading leads a scan by scoring this fraction of the scan's best score above every
    # other reading shown, at least one beam and at most tracker.LEAD_BEAMS (2). Chosen
    # between the two measured views: from afar (best score 80-330) the true reading's
    # one-beam lead is kept over the drive (0.3-1.2 %); up close (~730) a one-beam lead is
    # the beams' rounding at the walls' ends (0.14 %); docs/perception.md, "Evidence across
    # scans"
    track_evidence_lead_ratio: float = 0.003  # -
    # The tracker remembers scans taken this far apart (m, sensor travel) ...
    track_keyframe_spacing: float = 1.0  # m
    # ... up to this many (the last ~15 m of the path; chosen): a reading that first appears
    # later (a wall seen edge-on leaves it uncontradicted) is checked against them and not
    # kept if earlier views contradict it
    track_keyframes: int = 15  # scans
    track_stale_after_s: float = 0.5  # s, an estimate older than this is stale (2.5 scans @ 5 Hz)
    track_quality_decay_s: float = 10.0  # s, quality decays as exp(-age / this)
    # --- the paper's chain (method="paper") ---
    paper_dbscan_eps: float = 0.5  # m (sklearn default; paper gives none)
    paper_dbscan_min_samples: int = 5  # (sklearn default)
    paper_gmm_components: int = 3  # M, one per wall (paper)
    paper_seed: int = 0  # random_state of GaussianMixture and RANSACRegressor
    paper_sigma_pos: float = 0.5  # m, nominal sigma reported as its covariance (no model)
    paper_sigma_theta: float = math.radians(10.0)  # rad, likewise

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        for f in dataclasses.fields(self):
            if f.name == "method":
                continue
            value = getattr(self, f.name)
            if isinstance(f.default, int):
                _integer(f.name, value, _INT_MIN.get(f.name, 1))
            elif f.name in _FRACTIONS:
                _fraction(f.name, value, allow_zero=f.name != "score_cos_floor")
            else:
                _positive(f.name, value, allow_zero=f.name in _ALLOW_ZERO)
        if self.min_range >= self.max_range:
            raise ValueError(f"min_range ({self.min_range}) must be below max_range "
                             f"({self.max_range})")
        if self.score_block_weight < 1.0:
            raise ValueError(f"score_block_weight must be >= 1, got {self.score_block_weight!r}")
        if self.noise_adapt_ratio < 1.0:
            raise ValueError(f"noise_adapt_ratio must be >= 1, got {self.noise_adapt_ratio!r}")
        if self.report_min_walls > 3:
            raise ValueError(f"report_min_walls must be 1, 2 or 3 (walls of the U), got "
                             f"{self.report_min_walls!r}")
        if self.parallel_tol >= math.pi / 10:
            raise ValueError(f"parallel_tol must be below pi/10 rad (it is widened up to "
                             f"2.5 x), got {self.parallel_tol!r}")


# validation: every float field is a finite number > 0 unless listed here
_ALLOW_ZERO = frozenset({"min_range", "corner_exclusion", "score_pose_tol",
                         "score_contra_weight", "intrude_margin", "dropout_excuse",
                         "structure_margin", "structure_extend"})
_FRACTIONS = frozenset({"score_cos_floor", "max_contra_ratio", "hypothesis_keep_ratio",
                        "dropout_floor", "spray_floor", "wall_through_ratio",
                        "track_evidence_share", "track_evidence_lead_ratio"})
# integer fields are >= 1 unless listed here
_INT_MIN = {"ransac_score_points": 2, "line_min_inliers": 2, "paper_gmm_components": 2,
            "max_fit_points": 10, "max_score_beams": 10, "ransac_seed": 0, "paper_seed": 0}


__all__ = ["PerceptionConfig", "METHODS"]
