"""Train a Soft Actor-Critic agent on mppidock's docking environment (stable-baselines3).

An optional starting point for learning-based docking research, not part of the tests or of
CI: it needs the ``rl`` extra (``pip install -e '.[rl]'``: stable-baselines3 and torch).
The observation is the environment's ``Dict`` (``MultiInputPolicy``); the reward is the
environment's own (the negative weighted cost terms, a success bonus and a collision
penalty: docs/gym.md, "Rewards"). After training, the agent is evaluated on
``--eval-episodes`` seeded episodes, the same seeds as ``examples/gym_baseline.py`` uses, so
its docked share and mean return can be set beside the MPPI baseline's.

Usage: python examples/train_sac.py [--env DockingState-v0] [--scenario front]
       [--timesteps 200000] [--seed 0] [--duration S] [--eval-episodes 10] [--out runs/sac]

Writes OUT/sac_model.zip (the trained agent, ``stable_baselines3.SAC.load`` reads it; written
to a temporary name, then renamed) and prints the evaluation. Expect hours of CPU for an
agent that docks; ``--timesteps 1000`` only checks that everything runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import mppidock.envs  # noqa: F401 - registers the environments


def evaluate(model, env_id: str, scenario: str, episodes: int, seed: int,
             duration: float | None) -> list[dict]:
    """Run the trained ``model`` deterministically on seeds ``seed .. seed + episodes - 1``."""
    env = gym.make(f"mppidock/{env_id}", scenario=scenario, duration=duration)
    rows = []
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=seed + i)
            total, done = 0.0, False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, reward, term, trunc, info = env.step(action)
                total += float(reward)
                done = term or trunc
            rows.append({"seed": seed + i, "outcome": info["outcome"], "return": total})
            print(f"{scenario:6s} seed {seed + i:4d}  {info['outcome']:8s}  return "
                  f"{total:9.1f}")
    finally:
        env.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="DockingState-v0",
                    choices=["Docking-v0", "DockingState-v0"])
    ap.add_argument("--scenario", default="front",
                    choices=["front", "side", "behind", "harbour"])
    ap.add_argument("--timesteps", type=int, default=200_000, help="training steps (>= 1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of training and evaluation")
    ap.add_argument("--duration", type=float, default=None,
                    help="episode time limit [s] (default: the configuration's, 150 s)")
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--out", default="runs/sac", help="folder for sac_model.zip")
    args = ap.parse_args(argv)
    if args.timesteps < 1 or args.eval_episodes < 0:
        ap.error(f"--timesteps must be >= 1 and --eval-episodes >= 0, got {args.timesteps} "
                 f"and {args.eval_episodes}")
    try:
        from stable_baselines3 import SAC
    except ImportError:
        print("train_sac.py needs the 'rl' extra: pip install -e '.[rl]' (stable-baselines3)",
              file=sys.stderr)
        return 1
    env = gym.make(f"mppidock/{args.env}", scenario=args.scenario, random_start=True,
                   duration=args.duration)
    env.reset(seed=args.seed)  # the episodes' seeds follow from it (docs/gym.md, "Seeding")
    model = SAC("MultiInputPolicy", env, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.timesteps, progress_bar=False)
    env.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "sac_model.tmp.zip"
    model.save(tmp)
    os.replace(tmp, out / "sac_model.zip")
    print(f"trained {args.timesteps} steps on {args.env} ({args.scenario}, random starts); "
          f"wrote {out / 'sac_model.zip'}")
    if args.eval_episodes:
        rows = evaluate(model, args.env, args.scenario, args.eval_episodes, args.seed,
                        args.duration)
        docked = sum(r["outcome"] == "docked" for r in rows)
        print(f"docked {docked}/{len(rows)}; mean return "
              f"{np.mean([r['return'] for r in rows]):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
