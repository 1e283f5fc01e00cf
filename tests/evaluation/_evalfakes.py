"""Fast fake episode functions for the evaluation tests (module level: picklable by
reference, so spawned worker processes can import them)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import zlib

import numpy as np

from mppidock.sim.episode import METRIC_KEYS


def timeless_summary(path) -> dict:
    """A campaign's summary.json without what depends on the wall clock or the machine
    (``campaign.wall_time_s``, ``campaign.sessions``, ``provenance``)."""
    with open(path) as fh:
        s = json.load(fh)
    for k in ("wall_time_s", "sessions"):
        s["campaign"].pop(k)
    s.pop("provenance")
    return s


def fake_metrics(spec) -> dict:
    """Deterministic metrics from (seed, config name): ~60 % docked, 10 % collided."""
    rng = np.random.default_rng([spec.seed, zlib.crc32(spec.config.name.encode())])
    u = rng.random()
    outcome = "docked" if u < 0.6 else ("collided" if u < 0.7 else "timeout")
    success = outcome == "docked"
    m = {k: None for k in METRIC_KEYS}
    m.update(
        outcome=outcome, success=success, strict_success=success and rng.random() < 0.5,
        collided=outcome == "collided",
        docked_at_s=float(rng.uniform(20, 90)) if success else None,
        position_error_m=float(rng.uniform(0.01, 0.3) if success else rng.uniform(0.3, 12)),
        heading_error_deg=float(rng.uniform(0, 15) if success else rng.uniform(0, 180)),
        final_speed_mps=float(rng.uniform(0, 0.3)), final_yaw_rate_radps=0.01,
        max_speed_mps=float(rng.uniform(0.3, 1.0)),
        max_speed_in_zone_mps=float(rng.uniform(0.1, 0.5)),
        min_clearance_m=float(rng.uniform(-0.1, 1.0)) if outcome == "collided"
        else float(rng.uniform(0.05, 1.0)),
        path_length_m=float(rng.uniform(5, 30)), path_efficiency=float(rng.uniform(0.3, 1)),
        mean_jerk=float(rng.uniform(0, 0.2)),
        left_berth=(bool(rng.random() < 0.2) if success and spec.hold_after > 0 else None),
        sim_time_s=100.0, wall_time_s=0.0, startup_s=0.0, scenario=spec.scenario,
        seed=spec.seed, start=list(spec.start), dock=list(spec.dock), backend=spec.backend,
        oracle_dock=spec.oracle_dock,
        current=[spec.disturbance.current_speed, spec.disturbance.current_dir],
        wind=[spec.disturbance.wind_force, spec.disturbance.wind_dir], error=None,
    )
    return m


class _Result:
    def __init__(self, metrics):
        self.metrics = metrics
        self.log = {"t": np.zeros(3)}


def fake_episode(spec):
    """Returns an EpisodeResult-like object (metrics + log)."""
    return _Result(fake_metrics(spec))


def crashing_episode(spec):
    """Raises for every seed divisible by 3; otherwise as fake_episode."""
    if spec.seed % 3 == 0:
        raise RuntimeError(f"boom at seed {spec.seed}")
    return fake_episode(spec)


def sleepy_episode(spec):
    """fake_episode after sleeping FAKE_SLEEP_S seconds (default 0.05)."""
    time.sleep(float(os.environ.get("FAKE_SLEEP_S", "0.05")))
    return fake_episode(spec)


def dying_episode(spec):
    """Kills its worker process outright when the seed is FAKE_DIE_SEED."""
    if str(spec.seed) == os.environ.get("FAKE_DIE_SEED"):
        os._exit(3)
    return fake_episode(spec)


def bad_metrics_episode(spec):
    """Returns metrics without the required keys."""
    return {"outcome": "docked"}


def env_episode(spec):
    """fake_episode, with the worker's thread settings in the error field."""
    m = fake_metrics(spec)
    m["error"] = ",".join(os.environ.get(k, "-") for k in
                          ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS"))
    return m


def dead_on_arrival_episode(spec):
    """Every worker dies at once (as one that cannot even start would)."""
    os._exit(4)


def flaky_episode(spec):
    """Kills its worker the first time it runs the seed FAKE_DIE_SEED (a marker file under
    FAKE_MARKER_DIR remembers it), then runs as fake_episode."""
    if str(spec.seed) == os.environ.get("FAKE_DIE_SEED"):
        marker = os.path.join(os.environ["FAKE_MARKER_DIR"], f"died-{spec.seed}")
        if not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(5)
    return fake_episode(spec)


def eval_subprocess(argv, sleep_s):
    """``mppidock eval argv`` in a new process session with :func:`sleepy_episode` (each
    episode sleeps ``sleep_s`` [s]) in place of the real episode; stdout / stderr piped."""
    here = os.path.dirname(os.path.abspath(__file__))
    repo = os.path.dirname(os.path.dirname(here))
    code = (
        "import sys\n"
        f"sys.path.insert(0, {here!r})\n"
        "import _evalfakes\n"
        "import mppidock.commands.eval as e\n"
        "e.EPISODE_FN = _evalfakes.sleepy_episode\n"
        "from mppidock.cli import main\n"
        "if __name__ == '__main__':\n"
        f"    sys.exit(main({argv!r}))\n"
    )
    env = {**os.environ, "FAKE_SLEEP_S": str(sleep_s)}
    env["PYTHONPATH"] = os.pathsep.join([os.path.join(repo, "src"), env.get("PYTHONPATH", "")])
    return subprocess.Popen([sys.executable, "-c", code], env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
