"""Compare finished campaigns: ``mppidock report DIR1 DIR2 ...``.

Each campaign directory (written by ``mppidock eval``) contributes one *label* per
configuration it ran: the configuration's name when that is unique over all the directories,
else ``<folder>/<config>`` (and ``<index>:<folder>/<config>`` when even that repeats). The
comparison reads ``summary.json`` (the statistics) and ``episodes.jsonl`` (the distributions)
and never writes into the campaigns; a trailing partial record line of a campaign still
running is ignored, as its summary does.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mppidock.errors import ParameterError
from mppidock.evaluation.params import FORMAT
from mppidock.evaluation.report import _num, _pair, success_cells
from mppidock.evaluation.store import CAMPAIGN_FILE, EpisodeStore

SUMMARY_FILE = "summary.json"
RECORDS_FILE = "episodes.jsonl"


@dataclass
class Comparison:
    """What ``mppidock report`` compares: ``groups[label][family]`` (``summary.json``
    groups), ``records[label]`` (episode records), the families in first-seen order and the
    source of each label (``(directory, config)``)."""

    groups: dict[str, dict[str, dict]] = field(default_factory=dict)
    records: dict[str, list[dict]] = field(default_factory=dict)
    families: list[str] = field(default_factory=list)
    sources: dict[str, tuple[str, str]] = field(default_factory=dict)


def _bad(where: str, what: str) -> ParameterError:
    return ParameterError("dirs", "{where}: {what}", where=where, what=what)


def load_campaign(path: str | os.PathLike) -> tuple[dict, list[dict]]:
    """``(summary, records)`` of one finished (or interrupted) campaign directory;
    ``ParameterError`` naming the directory when it is not one."""
    d = Path(path)
    if not d.is_dir():
        raise _bad(str(path), "not a folder (expected a campaign directory written by "
                              "mppidock eval)")
    if not (d / CAMPAIGN_FILE).is_file() or not (d / SUMMARY_FILE).is_file():
        raise _bad(str(path), f"no {CAMPAIGN_FILE} and {SUMMARY_FILE} (expected a campaign "
                              "directory written by mppidock eval)")
    try:
        summary = json.loads((d / SUMMARY_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _bad(str(d / SUMMARY_FILE), f"cannot be read ({exc})") from None
    if not isinstance(summary, dict) or summary.get("format") != FORMAT:
        raise _bad(str(d / SUMMARY_FILE), f"not an mppidock campaign summary ({FORMAT})")
    records = EpisodeStore(d / RECORDS_FILE).load(repair=False)
    return summary, records


def compare(dirs: Sequence[str | os.PathLike]) -> Comparison:
    """Load every campaign of ``dirs`` and label its configurations (module docstring)."""
    if not dirs:
        raise ParameterError("dirs", "{dirs} needs at least one campaign directory")
    loaded = [(str(d), *load_campaign(d)) for d in dirs]
    pairs = [(d, name) for d, summary, _ in loaded for name in summary["campaign"]["configs"]]
    names = [name for _, name in pairs]
    folders = [f"{Path(d).name}/{name}" for d, name in pairs]
    labels = []
    for i, (name, folder) in enumerate(zip(names, folders, strict=True)):
        if names.count(name) == 1:
            labels.append(name)
        elif folders.count(folder) == 1:
            labels.append(folder)
        else:
            labels.append(f"{i + 1}:{folder}")
    out = Comparison()
    k = 0
    for d, summary, records in loaded:
        for fam in summary["campaign"]["scenarios"]:
            if fam not in out.families:
                out.families.append(fam)
        for name in summary["campaign"]["configs"]:
            label = labels[k]
            k += 1
            out.groups[label] = summary["results"][name]
            out.records[label] = [r for r in records if r["config"] == name]
            out.sources[label] = (d, name)
    return out


HEAD = ("family", "label", "episodes", "docked [95% CI]", "strict", "collided",
        "docked at med/p95 [s]", "pos. err. med/p95 [m]", "heading err. med/p95 [deg]",
        "thrust rate med [N]")


def comparison_markdown(cmp: Comparison) -> str:
    """The comparison table (one row per family and label, labels side by side within a
    family, then ``all`` where a campaign pooled several families) and each label's
    source."""
    families = list(cmp.families)
    if any("all" in g for g in cmp.groups.values()) and len(families) > 1:
        families.append("all")
    rows = []
    for fam in families:
        for label, per in cmp.groups.items():
            g = per.get(fam)
            if not g:
                rows.append([fam, label, "-", "not run", "-", "-", "-", "-", "-", "-"])
                continue
            n = g["episodes"]
            docked, strict = success_cells(g)
            rate = g.get("thrust_rate_mean_n") or {}
            rows.append([fam, label, str(n), docked, strict, str(g["collisions"]),
                         _pair(g["docked_at_s"], 1), _pair(g["position_error_m"]),
                         _pair(g["heading_error_deg"], 1), _num(rate.get("median"), 3)])
    lines = ["| " + " | ".join(HEAD) + " |", "|" + "|".join("---" for _ in HEAD) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "Labels:"]
    lines += [f"- `{label}`: configuration `{name}` of `{d}`"
              for label, (d, name) in cmp.sources.items()]
    return "\n".join(lines) + "\n"
