"""Command-line interface: ``mppidock <command> ...``.

Exit codes:

- 0 success (``run`` returns 0 whether or not the vessel docked);
- 2 bad input: one line on stderr naming the flag or TOML key, the value and what is
  expected, and nothing written. Every command checks all of its input (values, bounds of
  :mod:`mppidock.bounds`, output paths) before any work starts. Bad input is a
  :class:`~mppidock.errors.ParameterError` wherever it is raised, a usage error of the
  parser, or any ``ValueError`` raised while the command checks its input (before it calls
  :func:`start_work`);
- 1 a failure of the environment (no X display for ``--gui``, a missing optional package:
  one line), or an unexpected failure: any other exception, including a ``ValueError`` once
  the work has started (the traceback, then one line);
- 130 interrupted by Ctrl-C (SIGINT) or SIGTERM, handled alike (:mod:`mppidock.signals`):
  what is finished is kept (``run``: the partial episode, outcome ``interrupted``; ``eval``:
  the finished episodes, continue with ``--resume``).

Library errors name parameters (:mod:`mppidock.errors`); a command's parser sets
``flag_names`` (parameter -> flag wording) and the line printed here uses its flags.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import traceback

# Each command lives in its own module exposing ``register(subparsers)``; the parser built
# there sets ``func(args) -> int``.
COMMAND_MODULES = (
    "mppidock.commands.scan",
    "mppidock.commands.run",
    "mppidock.commands.eval",
    "mppidock.commands.replay",
    "mppidock.commands.report",
    "mppidock.commands.config",
    "mppidock.commands.mission",
    "mppidock.commands.tune",
)


class UsageError(ValueError):
    """Bad input from the command line (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit code 2
        raise UsageError(message)


def start_work(args: argparse.Namespace) -> None:
    """Called by a command once its input is checked, as its work begins: from then on a
    plain ``ValueError`` is a failure (exit 1 with its traceback), not bad input."""
    args.working = True


def nonempty(text: str) -> str:
    """argparse type: a string that is not empty."""
    if text == "":
        raise argparse.ArgumentTypeError("expected a value, got an empty string")
    return text


def finite_float(text: str) -> float:
    """argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mppidock", description=__doc__.splitlines()[0])
    from mppidock import __version__

    parser.add_argument("--version", action="version", version=f"mppidock {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (see the module docstring)."""
    from mppidock.errors import ParameterError, worded
    from mppidock.signals import stop_on_signals

    argv = sys.argv[1:] if argv is None else list(argv)
    args = None

    def names():
        return getattr(args, "flag_names", {})

    try:
        with stop_on_signals():
            parser = build_parser()
            args = parser.parse_args(argv)
            args.argv = argv
            return int(args.func(args))
    except (UsageError, ParameterError) as exc:
        print(f"mppidock: error: {worded(exc, names())}", file=sys.stderr)
        return 2
    except ValueError as exc:
        if not getattr(args, "working", False):  # raised while checking the input
            print(f"mppidock: error: {worded(exc, names())}", file=sys.stderr)
            return 2
        traceback.print_exc()
        print(f"mppidock: unexpected failure: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mppidock: interrupted", file=sys.stderr)
        return 130
    except RuntimeError as exc:  # the environment cannot do what was asked
        print(f"mppidock: error: {worded(exc, names())}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: keep the traceback for the report
        traceback.print_exc()
        print(f"mppidock: unexpected failure: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
