"""The thruster fault detector's rules in numbers (docs/faults.md, "Handling" and
"Detection threshold", gives the reasons): shares, counts and bounds of
:class:`~mppidock.faults.detect.ThrusterFaultDetector`, each with its unit."""

EXPLAINED = 0.8  # -, share of the window's residual energy a fault hypothesis must explain
MARGIN = 0.15  # -, and a reduced thruster this much more than the mismatch hypothesis
ZERO_BAND = 0.5  # N, a fitted stuck value this close to zero is taken as zero
REDUCED_MAX = 0.9  # -, a share above this is no reduced thruster
LOST_GAIN = 0.25  # -, a reduced thruster delivering less than this share is taken as lost
STUCK_T = 3.0  # -, standard errors a fitted stuck value must be from zero (else: lost)
NOISE_FLOOR = 0.05  # N (per thruster), the residual's floor in the information criterion
MIN_TICKS = 4  # ticks of a suspicion before it is diagnosed
CONFIRM = 3  # consecutive ticks the same first fault must be the best hypothesis
CONFIRM_MORE = 6  # the same, for a fault while another is known (or a re-fit)
SUSPECT_K = 3.0  # -, a suspicion needs this many times the quiet residual's RMS too
NOISE_TAU = 100  # ticks, the time constant of that RMS (updated on quiet ticks)
# N: the least detection threshold. Where the quiet residual is small (the true state, or a
# plant that is the model) the threshold is SUSPECT_K x that residual's RMS, between this
# floor and ``detect_threshold_n``: sway thrusters lost while asked for 0.04-0.13 N, the
# residual exactly the loss, were not diagnosed within 2 s under the fixed 0.15 N (10 of
# the 13 thruster-loss episodes of the 50-per-family campaign that missed it:
# docs/faults.md, "Detection threshold"). The floor is the information criterion's noise
# floor: below it a residual counts as noise.
THRESHOLD_FLOOR = NOISE_FLOOR
NOISE_MIN_TICKS = 10  # quiet ticks before that RMS is trusted (until then the fixed one)
# N: the thrust a second fault, a pair or a re-fit must leave undelivered on average (a
# stale reference or a plant mismatch near the berth, where the commands are tenths of a
# newton, looked like both surge thrusters lost)
SECOND_MIN_N = 1.0
RELEASE = 3  # windows a suspicion no fault explains is kept before it is dropped
ALPHA_MAX = 0.5  # -, the mismatch hypothesis' thrust factor bound (a plant +-50 %)
BETA_MAX = 1.0  # -, its damping factor bound
# N (weighted, per axis): its constant's bound (a stuck thruster's push must not pass for a
# stale reference; the reference was off by 0.2-0.45 N under a 30 % plant mismatch)
OFFSET_MAX = 0.5
# N (weighted, RMS per tick): a fault's own signature over the window must differ this much
# from the best bounded mismatch fitted to it, else the window cannot tell the fault from a
# healthy plant that is not the model (under a 30 % heavier plant a thruster near the berth,
# commanded a steady 1.4-1.6 N, looked stuck at 1.67 N: its signature differed by 0.055 N;
# a thruster halved while commanded 3 N sines differs by 0.11-0.3 N within 0.4-1 s)
DISTINCT_N = 0.1
