"""A study's report: ``trials.csv``, ``report.md``, ``report.png`` and ``best.toml``.

Written (each atomically) at the end of every ``mppidock tune`` session from the study's
storage, so they describe every machine's trials. ``best.toml`` is the best finished trial's
configuration as a file ``--config`` reads: the base (``preset = ...`` or the base TOML's own
keys) with the trial's values, named ``<study>-best``. Parameter importance is Optuna's
fANOVA (``FanovaImportanceEvaluator(seed=0)``) over the finished trials; it needs at least
two of them whose values differ (else the report says why it is missing).
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from pathlib import Path
from typing import Any

from mppidock.config import PRESETS, load_config, to_toml
from mppidock.io import save_figure, write_text
from mppidock.tune.space import SearchSpace, nested

ATTR_COLUMNS = ("successes", "episodes", "planned", "wilson_lower", "median_docked_s",
                "median_thrust_rate_n")


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _scored(trial) -> bool:
    """Only a finished trial has a score (a pruned one's value is its pruning bound)."""
    return trial.state.name == "COMPLETE" and trial.value is not None


def best_config_toml(space: SearchSpace, values: dict[str, Any], name: str) -> str:
    """TOML text of the base configuration with ``values``, named ``name``."""
    if space.base in PRESETS:
        data: dict[str, Any] = {"preset": space.base}
    else:
        data = tomllib.loads(Path(space.base).read_text())
    data["name"] = name
    for section, fields in nested(values).items():
        table = data.setdefault(section, {})
        table.update(fields)
    head = {k: data.pop(k) for k in ("preset", "name") if k in data}
    return to_toml({**head, **data})


def importances(study) -> tuple[dict[str, float] | None, str | None]:
    """fANOVA importance of each parameter, or ``(None, why)``."""
    import optuna
    from optuna.trial import TrialState

    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(complete) < 2:
        return None, f"needs at least 2 finished trials, has {len(complete)}"
    try:
        ev = optuna.importance.FanovaImportanceEvaluator(seed=0)
        return dict(optuna.importance.get_param_importances(study, evaluator=ev)), None
    except (ValueError, RuntimeError, ZeroDivisionError) as exc:
        return None, f"{type(exc).__name__}: {exc}"


def write_study_report(study, space: SearchSpace, study_dir: Path) -> dict[str, Any]:
    """Write the report files; returns their paths and ``best`` (``number``, ``score``,
    ``values``, ``toml``) or ``best = None`` before any finished trial."""
    from optuna.trial import TrialState

    trials = [t for t in study.get_trials(deepcopy=False) if t.state != TrialState.WAITING]
    names = [p.name for p in space.params]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["number", "state", "score", *ATTR_COLUMNS, *names, "base"])
    for t in trials:
        w.writerow([t.number, t.state.name, repr(t.value) if _scored(t) else "",
                    *["" if t.user_attrs.get(a) is None else t.user_attrs.get(a)
                      for a in ATTR_COLUMNS],
                    *[t.params.get(n, "") for n in names], bool(t.user_attrs.get("base"))])
    files: dict[str, Any] = {"trials_csv": study_dir / "trials.csv",
                             "report_md": study_dir / "report.md",
                             "report_png": study_dir / "report.png"}
    write_text(files["trials_csv"], buf.getvalue())

    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    best = max(complete, key=lambda t: (t.value, -t.number)) if complete else None
    imp, why = importances(study)
    counts = {s: sum(t.state.name == s for t in trials)
              for s in ("COMPLETE", "PRUNED", "FAIL", "RUNNING")}
    episodes = sum(int(t.user_attrs.get("episodes") or 0) for t in trials)
    lines = [f"# Tuning study `{study.study_name}`", "",
             f"Base `{space.base}`; each trial: {space.campaign.episodes} episode(s) x "
             f"{', '.join(space.campaign.scenarios)} (campaign seed {space.campaign.seed}); "
             f"score = Wilson 95 % lower bound of success, ties broken by median docking time "
             f"and smoothness (docs/scaling.md).", "",
             f"Trials: {len(trials)} ({counts['COMPLETE']} complete, {counts['PRUNED']} "
             f"pruned, {counts['FAIL']} failed, {counts['RUNNING']} running); episodes run: "
             f"{episodes}.", ""]
    if best is not None:
        lines += [f"Best: trial {best.number}, score {best.value:.4f} "
                  f"({best.user_attrs.get('successes')}/{best.user_attrs.get('planned')} "
                  f"docked); configuration in `best.toml`.", ""]
    head = ["trial", "state", "score", "docked", "median docked [s]",
            "median thrust rate [N]", *names]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t in trials:
        a = t.user_attrs
        docked = (f"{a.get('successes')}/{a.get('episodes')}" if a.get("episodes") is not None
                  else "-")
        mark = " (base)" if a.get("base") else ""
        lines.append("| " + " | ".join([f"{t.number}{mark}", t.state.name.lower(),
                                        _fmt(t.value if _scored(t) else None), docked,
                                        _fmt(a.get("median_docked_s")),
                                        _fmt(a.get("median_thrust_rate_n")),
                                        *[_fmt(t.params.get(n)) for n in names]]) + " |")
    lines += ["", "## Parameter importance (fANOVA)", ""]
    if imp is None:
        lines.append(f"Not available: {why}.")
    else:
        lines += ["| parameter | importance |", "|---|---|"]
        lines += [f"| {k} | {v:.3f} |" for k, v in imp.items()]
    write_text(files["report_md"], "\n".join(lines) + "\n")
    _figure(trials, imp, files["report_png"])
    if best is not None:
        toml_text = best_config_toml(space, dict(best.params), f"{study.study_name}-best")
        files["best_toml"] = study_dir / "best.toml"
        write_text(files["best_toml"], toml_text)
        load_config(str(files["best_toml"]))  # it must read back (ValueError: a bug)
        files["best"] = {"number": best.number, "score": best.value,
                         "values": dict(best.params), "attrs": dict(best.user_attrs)}
    return files


def _figure(trials, imp, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    colors = {"COMPLETE": "tab:blue", "PRUNED": "tab:gray", "FAIL": "tab:red",
              "RUNNING": "tab:orange"}
    best, xs, ys = -math.inf, [], []
    for t in trials:
        value = t.value if _scored(t) else t.user_attrs.get("wilson_lower")
        if value is not None:
            ax1.scatter(t.number, value, color=colors.get(t.state.name, "k"), s=18,
                        label=t.state.name.lower())
        if t.state.name == "COMPLETE":
            best = max(best, t.value)
            xs.append(t.number)
            ys.append(best)
    if xs:
        ax1.step(xs, ys, where="post", color="tab:green", label="best so far")
    handles, labels = ax1.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    if uniq:
        ax1.legend(uniq.values(), uniq.keys(), fontsize=8)
    ax1.set_xlabel("trial")
    ax1.set_ylabel("score (pruned: Wilson lower bound so far)")
    ax1.set_title("trials")
    if imp:
        ax2.barh(list(imp)[::-1], list(imp.values())[::-1], color="tab:blue")
        ax2.set_xlabel("fANOVA importance")
    else:
        ax2.text(0.5, 0.5, "importance not available", ha="center", va="center")
        ax2.set_axis_off()
    ax2.set_title("parameter importance")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)


__all__ = ["best_config_toml", "importances", "write_study_report"]
