"""``mppidock config``: print the effective configuration as TOML."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser("config", help="print the effective configuration as TOML",
                       description="Print the effective configuration (a preset or a TOML "
                                   "file of overrides applied to its preset) as TOML; the "
                                   "output is itself a valid --config file.")
    p.add_argument("--config", default=None,
                   help="built-in configuration (default, paper) or a TOML file")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from mppidock.config import load_config, to_dict, to_toml

    cfg = load_config(args.config)
    data = to_dict(cfg)
    preset = "paper" if cfg.name == "paper" else "default"
    print(to_toml({"preset": preset, **data}), end="")
    return 0
