"""DockingLoop and its SuccessMonitor: every outcome path, driven by the controller, by an
agent's thrust and by injected failures; the compile notice."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mppidock.config import load_config
from mppidock.sim import warmup
from mppidock.sim.episode import run_episode
from mppidock.sim.loop import DockingLoop
from mppidock.sim.metrics import (
    DOCK_POS_M,
    LOG_COLUMNS,
    METRIC_KEYS,
    DockErrors,
    EpisodeMetrics,
    SuccessMonitor,
)
from mppidock.sim.spec import EpisodeSpec

DOCK = (10.0, -5.0, 0.0)
OK = DockErrors(0.2, 10.0, 0.05, 0.05)  # meets the success criteria, not the strict ones
STRICT = DockErrors(0.05, 1.0, 0.01, 0.01)  # meets both
OFF = DockErrors(0.5, 1.0, 0.01, 0.01)  # position error above DOCK_POS_M
STOP = [0.0, 0.0, 0.0, 0.0]


def _spec(start, **kw):
    return EpisodeSpec(config=load_config("default"), start=start, dock=DOCK, **kw)


def _feed(monitor, errors, start_index=0, dt=0.1):
    """Update with each of ``errors``; the index of the first update that returned True."""
    for k, e in enumerate(errors, start=start_index):
        if monitor.update(k, k * dt, e):
            return k
    return None


# ---------------------------------------------------------------- SuccessMonitor


def test_monitor_docks_once_the_criteria_held_for_hold_s():
    m = SuccessMonitor(dt=0.1, hold_s=1.0)  # 10 periods: the 11th good state completes it
    assert _feed(m, [OK] * 10) is None and not m.docked
    assert _feed(m, [OK], start_index=10) == 10
    assert m.docked_at_s == pytest.approx(0.0)  # 10 * 0.1 - 1.0: the hold's first state
    assert m.left_berth is None  # no watch after the hold
    assert m.strict is False  # OK is not strict


def test_monitor_break_restarts_the_hold_and_strict_needs_the_last_window():
    m = SuccessMonitor(dt=0.1, hold_s=10.0)  # 101 states; strict window 5 s = 50 states
    assert _feed(m, [OK] * 60 + [OFF]) is None and m.holding == 0
    # 51 loose then 50 strict states: the last 50 of the 101 are strict
    assert _feed(m, [OK] * 51 + [STRICT] * 50, start_index=61) == 161
    assert m.docked_at_s == pytest.approx(6.1) and m.strict is True
    m = SuccessMonitor(dt=0.1, hold_s=10.0)
    assert _feed(m, [STRICT] * 60 + [OK] + [STRICT] * 40) == 100
    assert m.strict is False  # one loose state 41 before the end, inside the window


def test_monitor_watches_the_berth_after_the_hold():
    m = SuccessMonitor(dt=0.1, hold_s=1.0, hold_after_s=0.5)
    assert _feed(m, [OK] * 11) is None and m.docked and m.left_berth is False
    assert _feed(m, [OK] * 4, start_index=11) is None  # 4 of the 5 periods after
    assert _feed(m, [OK], start_index=15) == 15 and m.left_berth is False
    m = SuccessMonitor(dt=0.1, hold_s=1.0, hold_after_s=0.5)
    _feed(m, [OK] * 11)
    assert _feed(m, [OK, OFF, OK, OK, OK], start_index=11) == 15 and m.left_berth is True
    m = SuccessMonitor(dt=0.1, hold_s=1.0, hold_after_s=0.5)
    m.collided()
    assert m.left_berth is None  # a collision before docking is not "leaving"
    _feed(m, [OK] * 11)
    m.collided()
    assert m.left_berth is True


# ---------------------------------------------------------------- outcomes through the loop


def test_agent_thrust_into_the_back_wall_collides():
    # Just outside the back wall's outer face, heading at it; the agent pushes ahead.
    with DockingLoop(_spec((12.8, -5.0, math.pi)), warm_up=None) as loop:
        loop.reset()
        while not loop.done:
            result = loop.step([6.0, 6.0, 0.0, 0.0])
        assert result.observation is not None and result.observation.collided
        m = loop.metrics().to_dict()
        log = loop.log()
    assert m["outcome"] == "collided" and m["collided"] is True and m["success"] is False
    assert m["docked_at_s"] is None and m["left_berth"] is None
    # the collision state is the last row (logged once more, after the last tick's row)
    assert log["clearance"][-1] <= 0.0 and np.all(log["clearance"][:-1] > 0.0)
    assert m["min_clearance_m"] == log["clearance"][-1]
    assert log["t"][-1] == pytest.approx(log["t"][-2] + 0.1)
    assert np.all(log["f0"] == 6.0)
    assert np.all(np.isnan(log["temperature"]))  # the controller was never asked


def _dock_then(loop, thrust):
    """Hold still at the dock until the monitor docks, then apply ``thrust``; the number
    of ticks after the hold."""
    loop.reset()
    while not loop.monitor.docked:
        loop.step(STOP)
    n = 0
    while not loop.done:
        loop.step(thrust)
        n += 1
    return n


def test_hold_after_reports_staying_leaving_and_colliding():
    # A vessel at rest on the dock pose stays there with zero thrust: docked at t = 0.
    spec = _spec(DOCK, hold_after=2.0)
    with DockingLoop(spec, warm_up=None) as loop:
        assert _dock_then(loop, STOP) == 20  # 2 s after the hold completed
        m = loop.metrics()
        assert m.outcome == "docked" and m.docked_at_s == pytest.approx(0.0)
        assert m.left_berth is False and m.collided is False
        assert m.sim_time_s == pytest.approx(12.0)  # hold done at tick 100, then 20 more
        # backing out through the open face: leaves the berth, still a success
        _dock_then(loop, [-6.0, -6.0, 0.0, 0.0])
        m = loop.metrics()
        assert m.outcome == "docked" and m.success and m.left_berth is True
        assert m.collided is False and m.position_error_m > DOCK_POS_M
    with DockingLoop(_spec(DOCK, hold_after=5.0), warm_up=None) as loop:
        _dock_then(loop, [6.0, 6.0, 0.0, 0.0])  # ahead into the back wall
        m = loop.metrics()
    assert m.outcome == "docked" and m.collided is True and m.left_berth is True
    assert m.min_clearance_m <= 0.0 and m.sim_time_s < 10.0 + 5.0


def test_short_duration_times_out():
    spec = _spec((0.0, -5.0, 0.0), duration=1.0, scenario="front")
    m = run_episode(spec).metrics
    assert m["outcome"] == "timeout" and m["success"] is False and m["collided"] is False
    assert m["sim_time_s"] == pytest.approx(1.0)
    assert m["docked_at_s"] is None and m["left_berth"] is None and m["error"] is None
    assert m["path_length_m"] > 0.0 and m["scenario"] == "front"


class _Fails:
    """Perception / controller stand-in that raises on call number ``at`` (0-based)."""

    def __init__(self, inner, at: int, method: str) -> None:
        self.inner, self.at, self.method, self.calls = inner, at, method, 0
        self.last = None

    def reset(self) -> None:
        self.inner.reset()

    def __getattr__(self, name):
        attr = getattr(self.inner, name)
        if name != self.method:
            return attr

        def call(*args):
            if self.calls == self.at:
                raise RuntimeError(f"injected failure in {name}")
            self.calls += 1
            out = attr(*args)
            self.last = getattr(self.inner, "last", None)
            return out
        return call


def test_perception_failing_at_the_first_scan_gives_an_error_and_an_empty_log():
    from mppidock.perception import DockPerception

    cfg = load_config("default")
    perception = _Fails(DockPerception(cfg.dock, cfg.perception), 0, "update")
    with DockingLoop(_spec((0.0, -5.0, 0.0)), perception=perception, warm_up=None) as loop:
        loop.reset()
        result = loop.step()
        assert result.done and result.outcome == "error" and result.tick is None
        with pytest.raises(RuntimeError, match="over"):
            loop.step()
        m = loop.metrics().to_dict()
        log = loop.log()
    assert m["error"] == "RuntimeError: injected failure in update"
    assert m["outcome"] == "error" and m["success"] is False and m["strict_success"] is False
    assert set(METRIC_KEYS) <= set(m)
    for key in ("position_error_m", "min_clearance_m", "path_length_m", "mean_jerk",
                "max_speed_mps", "perception_full_fraction"):
        assert m[key] is None, key
    assert m["sim_time_s"] == 0.0
    assert set(log) == set(LOG_COLUMNS) and all(v.shape == (0,) for v in log.values())


def test_controller_failing_mid_episode_keeps_the_rows_before():
    from mppidock.control.mppi import MPPIController

    cfg = load_config("default")
    ctl = _Fails(MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock,
                                np.random.default_rng(0)), 4, "command")
    with DockingLoop(_spec((0.0, -5.0, 0.0)), controller=ctl, warm_up=None) as loop:
        loop.reset()
        while not loop.done:
            loop.step()
        m = loop.metrics()
        log = loop.log()
    assert m.outcome == "error" and m.error == "RuntimeError: injected failure in command"
    assert log["t"].shape == (4,) and m.sim_time_s == pytest.approx(0.3)


def test_a_raising_progress_callback_ends_run_episode_as_error():
    def progress(t, state):
        if t > 0.5:
            raise ValueError("progress broke")

    m = run_episode(_spec((0.0, -5.0, 0.0), duration=3.0), progress=progress).metrics
    assert m["outcome"] == "error" and m["error"] == "ValueError: progress broke"
    assert m["sim_time_s"] == pytest.approx(1.0)  # progress runs every 10 ticks


# ---------------------------------------------------------------- the API


class _Recorder:
    """Controller stand-in: records what it was asked to steer to, holds still."""

    def __init__(self) -> None:
        self.targets, self.last = [], None

    def reset(self) -> None:
        self.targets.clear()

    def command(self, state, target):
        self.targets.append(target)
        return np.zeros(4)


def test_targets_reach_the_controller_and_bad_calls_raise():
    ctl = _Recorder()
    with DockingLoop(_spec((0.0, -5.0, 0.0)), controller=ctl, warm_up=None) as loop:
        with pytest.raises(RuntimeError, match="reset"):
            loop.step()
        loop.reset()
        estimate = loop.perceive()
        loop.step()
        assert ctl.targets[-1] is estimate  # default: the perceived dock
        loop.step(target=(3.0, -5.0, 0.5))
        assert ctl.targets[-1] == (3.0, -5.0, 0.5)
        with pytest.raises(ValueError, match="not both"):
            loop.step([0.0] * 4, target=(3.0, -5.0, 0.5))
        with pytest.raises(ValueError, match="4 finite"):
            loop.step([0.0, 0.0, float("nan"), 0.0])
        assert loop.index == 2 and len(ctl.targets) == 2  # the bad calls did nothing
    with DockingLoop(_spec((0.0, -5.0, 0.0), oracle_dock=True), controller=ctl,
                     warm_up=None) as loop:
        loop.reset()
        loop.step()
        assert np.array_equal(ctl.targets[-1], DOCK)  # the ablation's true dock


def test_stepping_by_hand_equals_run_episode_and_reset_replays():
    spec = _spec((0.0, -5.0, 0.0), duration=2.0, seed=3)
    ref = run_episode(spec)
    with DockingLoop(spec) as loop:
        for _ in range(2):
            loop.reset()
            while not loop.done:
                loop.step()
            log = loop.log()
            for col in LOG_COLUMNS:
                np.testing.assert_array_equal(log[col], ref.log[col], err_msg=col)
        m = loop.metrics()
    assert isinstance(m, EpisodeMetrics) and m.outcome == "timeout"
    timing = {"wall_time_s", "real_time_factor", "startup_s", "timing_ms"}
    mine = {k: v for k, v in m.to_dict().items() if k not in timing}
    theirs = {k: v for k, v in ref.metrics.items() if k not in timing}
    assert mine == theirs and list(m.to_dict()) == list(ref.metrics)


def test_compile_notice_only_when_the_kernels_are_not_ready(monkeypatch):
    from mppidock.sim.simulator import Observation

    cfg = load_config("default")
    obs = Observation(0.0, np.array([0.0, -5.0, 0.0, 0.0, 0.0, 0.0]), np.zeros(4), None,
                      1.0, False)
    said = []
    cache = warmup.WarmUp()
    monkeypatch.setattr(warmup, "kernels_ready", lambda precision="float64": True)
    assert cache.announce(said.append) is False and said == []
    monkeypatch.setattr(warmup, "kernels_ready", lambda precision="float64": False)
    assert cache.announce(said.append) is True
    assert cache.announce(said.append) is False  # once
    assert said == [warmup.COMPILE_NOTICE]
    assert cache(cfg, obs) is True
    assert cache(cfg, obs) is False  # same shape: nothing to do
    # The loop says it when built, before anything compiles; silent without a notice.
    with DockingLoop(_spec((0.0, -5.0, 0.0)), warm_up=warmup.WarmUp(), notice=said.append):
        assert said == [warmup.COMPILE_NOTICE] * 2
    with DockingLoop(_spec((0.0, -5.0, 0.0)), warm_up=warmup.WarmUp()):
        assert len(said) == 2


def test_kernels_ready_reads_the_cache_state(tmp_path):
    import os
    import subprocess
    import sys

    code = "from mppidock.sim.warmup import kernels_ready; print(kernels_ready())"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "False"  # an empty cache folder, nothing compiled yet
    from mppidock.control.mppi import MPPIController

    cfg = load_config("default")
    MPPIController(cfg.vessel, cfg.mppi, cfg.cost, cfg.dock,
                   np.random.default_rng(0)).command(np.zeros(6), DOCK)
    assert warmup.kernels_ready() is True  # compiled in this process
    # At float32 the generated kernel's rollouts count too (the float64 kernels taken as
    # ready here, to leave it the only one missing from the empty cache folder).
    code = ("from mppidock.control import kernel; "
            "kernel.CALL_KERNELS = kernel.ROLLOUT_KERNELS = (); "
            "from mppidock.sim.warmup import kernels_ready; "
            "print(kernels_ready('float64'), kernels_ready('float32'))")
    env["MPPIDOCK_CACHE_DIR"] = str(tmp_path / "gen")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "True False"
    mppi32 = dataclasses.replace(cfg.mppi, precision="float32")
    MPPIController(cfg.vessel, mppi32, cfg.cost, cfg.dock,
                   np.random.default_rng(0)).command(np.zeros(6), DOCK)
    assert warmup.kernels_ready("float32") is True


def test_reset_takes_a_new_start_and_seed_and_respawns_the_streams():
    def run(loop, **kw):
        loop.reset(**kw)
        while not loop.done:
            loop.step(STOP)
        return loop.log(), loop.metrics()

    with DockingLoop(_spec(DOCK, seed=7), controller=_Recorder(), warm_up=None) as loop:
        ref, _ = run(loop)
    with DockingLoop(_spec((0.0, -5.0, 0.0)), controller=_Recorder(), warm_up=None) as loop:
        with pytest.raises(ValueError, match="seed"):
            loop.reset(seed=-1)
        run(loop)  # consumes the seed-0 streams
        log, m = run(loop, start=DOCK, seed=7)
    assert m.start == list(DOCK) and m.seed == 7 and m.outcome == "docked"
    for col in ("x", "est_x", "est_y", "est_theta"):  # the LiDAR noise of seed 7 again
        np.testing.assert_array_equal(log[col], ref[col], err_msg=col)
