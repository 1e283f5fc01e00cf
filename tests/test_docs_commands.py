"""The command examples in README.md and docs/*.md are real: every ``--flag`` they name exists
on that subcommand, every concrete example parses, and every concrete ``mppidock run``
example passes the same validation the command does before it runs an episode."""

import re
import shlex
from pathlib import Path

import pytest

from mppidock.cli import UsageError, build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SUBCOMMANDS = ("run", "eval", "scan", "config", "report", "tune", "mission")
# A synopsis placeholder (X Y YAW, N, FILE.toml, ...) or alternatives (a|b): not concrete.
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_.]*$|\||\.\.\.|<")


def _commands(text: str) -> list[str]:
    """``mppidock <subcommand> ...`` strings from fenced / indented blocks and inline code."""
    found = []
    lines = text.splitlines()
    block: list[str] = []
    in_fence = False
    for line in lines:
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
            continue
        if in_fence or line.startswith("    "):
            block.append(line.strip())
    joined = "\n".join(block).replace("\\\n", " ")
    for line in joined.splitlines():
        line = re.sub(r"^(\$ |\.venv/bin/)", "", line.strip())
        if line.startswith("mppidock "):
            found.append(line)
    # inline code spans (they may wrap over a line break)
    outside = re.sub(r"```.*?```", "", text, flags=re.S)
    for span in re.findall(r"`([^`]+)`", outside):
        span = re.sub(r"^\.venv/bin/", "", " ".join(span.split()))
        if span.startswith("mppidock "):
            found.append(span.replace("\\|", "|"))
    return [c for c in found if c.split()[1] in SUBCOMMANDS]


def _tokens(cmd: str) -> list[str]:
    """The command's words, up to a shell redirection or pipe (``mppidock config > my.toml``)."""
    tokens = shlex.split(cmd, comments=True)
    for i, t in enumerate(tokens):
        if t in (">", ">>", "|", "&&", ";"):
            return tokens[:i]
    return tokens


def _examples():
    out = []
    for page in PAGES:
        for cmd in dict.fromkeys(_commands(page.read_text())):  # once per page
            out.append(pytest.param(cmd, id=f"{page.name}: {cmd[:60]}"))
    return out


EXAMPLES = _examples()


def _subparser(name: str):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices[name]


def test_the_pages_hold_examples_of_every_command():
    names = {c.values[0].split()[1] for c in EXAMPLES}
    assert names == set(SUBCOMMANDS)
    assert len(EXAMPLES) >= 20


@pytest.mark.parametrize("cmd", EXAMPLES)
def test_every_flag_named_in_an_example_exists(cmd):
    tokens = _tokens(cmd)
    flags = {t.strip("[]").split("=")[0] for t in tokens if t.strip("[]").startswith("--")}
    known = set(_subparser(tokens[1])._option_string_actions)
    assert flags <= known, f"{cmd!r}: unknown {sorted(flags - known)}"


@pytest.mark.parametrize("cmd", EXAMPLES)
def test_every_concrete_example_parses_and_runs_validate(cmd, tmp_path, monkeypatch):
    tokens = _tokens(cmd)
    # optional groups of a replay line ("[--duration S]") are a synopsis: leave them out
    text = " ".join(tokens)
    while re.search(r"\[[^\[\]]*\]", text):  # innermost first: "[--current S [DIR]]"
        text = re.sub(r"\[[^\[\]]*\]", "", text)
    tokens = text.split()
    if any(PLACEHOLDER.search(t) for t in tokens[1:]):
        pytest.skip("a synopsis with placeholders (its flags are checked above)")
    monkeypatch.chdir(tmp_path)
    # the TOML files the first-hour path writes before it uses them
    (tmp_path / "mine.toml").write_text('name = "mine"\n')
    (tmp_path / "my.toml").write_text('name = "my"\n')
    (tmp_path / "examples").symlink_to(ROOT / "examples")  # the shipped examples, as in a checkout
    try:
        args = build_parser().parse_args(tokens[1:])
    except UsageError as exc:
        pytest.fail(f"{cmd!r} does not parse: {exc}")
    if args.command == "run":
        from mppidock.commands.run import build_spec

        try:
            build_spec(args)
        except ValueError as exc:
            pytest.fail(f"{cmd!r} is refused: {exc}")
    assert callable(args.func)
