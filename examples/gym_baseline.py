"""The MPPI baseline through the Gymnasium environment: N episodes, success and return.

Each episode ``i`` is ``env.reset(seed=seed + i)``; with ``--random-start`` its start is drawn
from the scenario family as ``mppidock eval`` draws it for that seed, otherwise it is the
scenario's fixed start of ``mppidock run --scenario``. Prints one line per episode and a
summary (docked share, mean return, mean docking time).

Usage: python examples/gym_baseline.py [--env Docking-v0] [--scenario front] [--episodes 10]
       [--seed 0] [--random-start] [--current SPEED] [--wind FORCE] [--duration S]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import mppidock.envs  # noqa: F401 - registers the environments
from mppidock.envs import MPPIPolicy


def run(env_id: str, scenario: str, episodes: int, seed: int, random_start: bool,
        current: float = 0.0, wind: float = 0.0, duration: float | None = None,
        verbose: bool = True) -> list[dict]:
    """Run ``episodes`` episodes; one dict per episode (seed, outcome, return, time)."""
    kwargs = {"scenario": scenario, "random_start": random_start, "duration": duration}
    if current:
        kwargs["current"] = current
    if wind:
        kwargs["wind"] = wind
    env = gym.make(f"mppidock/{env_id}", **kwargs)
    policy = MPPIPolicy(env)
    rows = []
    try:
        for i in range(episodes):
            t0 = time.perf_counter()
            obs, info = env.reset(seed=seed + i)
            ret, done = 0.0, False
            while not done:
                obs, reward, terminated, truncated, info = env.step(policy(obs, info))
                ret += reward
                done = terminated or truncated
            m = info["metrics"]
            row = {"seed": seed + i, "outcome": info["outcome"], "return": ret,
                   "sim_time_s": info["t"], "docked_at_s": m["docked_at_s"],
                   "start": m["start"], "wall_s": time.perf_counter() - t0}
            rows.append(row)
            if verbose:
                print(f"{scenario:6s} seed {row['seed']:4d}  {row['outcome']:8s}  return "
                      f"{ret:9.1f}  t {row['sim_time_s']:6.1f} s  wall {row['wall_s']:5.1f} s",
                      flush=True)
    finally:
        env.close()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="Docking-v0", choices=["Docking-v0", "DockingState-v0"])
    ap.add_argument("--scenario", default="front",
                    choices=["front", "side", "behind", "harbour"])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    ap.add_argument("--random-start", action="store_true",
                    help="draw the start from the scenario family (as mppidock eval)")
    ap.add_argument("--current", type=float, default=0.0, help="current speed [m/s]")
    ap.add_argument("--wind", type=float, default=0.0, help="wind force [N]")
    ap.add_argument("--duration", type=float, default=None,
                    help="time limit [s] (default the configuration's, 150 s)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    rows = run(args.env, args.scenario, args.episodes, args.seed, args.random_start,
               args.current, args.wind, args.duration)
    docked = [r for r in rows if r["outcome"] == "docked"]
    times = [r["docked_at_s"] for r in docked if r["docked_at_s"] is not None]
    print(f"{args.env} {args.scenario}: docked {len(docked)}/{len(rows)} "
          f"({100 * len(docked) / len(rows):.1f} %), mean return "
          f"{np.mean([r['return'] for r in rows]):.1f}, mean docking time "
          f"{np.mean(times) if times else float('nan'):.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
