"""``mppidock tune``'s engine: an Optuna study whose trials are small seeded campaigns.

A study folder holds::

    study.json    the search space, storage, study name, sampler seed and this folder's id
    journal.log   the Optuna journal (the default storage; any RDB URL instead: --storage)
    tune.lock     held while a process works on the folder
    trials/NNNN/  trial NNNN's campaign (campaign.json, episodes.jsonl, summary.*)
    best.toml, report.md, trials.csv, report.png   (mppidock.tune.report)

Every trial runs :func:`~mppidock.evaluation.campaign.run_campaign` on the space's campaign
(the same starts for every trial) with one configuration, the base with the trial's values,
and is scored by :func:`~mppidock.tune.objective.score_records`. Trials run one after the
other; a trial's episodes run on the executor given (local processes or Ray).

Resuming (no lost and no repeated trial): a trial is marked with this folder's id as it is
asked for (signals deferred meanwhile). A trial left ``RUNNING`` by an interrupted or killed
process of this folder is taken up again by the next run on the folder: the same trial
(number and values) continues its campaign from its ``episodes.jsonl`` (finished episodes are
not re-run) and is then told. The budget counts every trial of the study that is finished or
running, so ``--trials N`` ends with N trials however often it was interrupted. The sampler is
re-seeded from (seed, trial number) before every new trial, so an interrupted and resumed study
asks for the same values as an uninterrupted one (one process per study; with several
machines on one storage the order of their trials decides).
"""

from __future__ import annotations

import math
import os
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mppidock import signals
from mppidock.errors import ParameterError, ParameterUnavailable
from mppidock.evaluation.campaign import run_campaign
from mppidock.evaluation.lock import CampaignLock
from mppidock.evaluation.params import ConfigEntry
from mppidock.evaluation.pool import Executor, make_executor
from mppidock.evaluation.store import CAMPAIGN_FILE, EPISODES_FILE, EpisodeStore
from mppidock.io import read_format_json, write_json
from mppidock.tune.objective import best_possible, score_records
from mppidock.tune.space import SearchSpace, parse_space

STUDY_FILE = "study.json"
JOURNAL_FILE = "journal.log"
LOCK_FILE = "tune.lock"
TRIALS_DIR = "trials"
FORMAT = "mppidock-tune/1"
PRUNERS = ("bound", "none")
MAX_TRIALS = 100_000
OPTUNA_INSTALL = "pip install 'mppidock[tune]' (or: pip install 'optuna>=3.5')"


def require_optuna() -> None:
    """:class:`ParameterUnavailable` (field ``tune``) unless Optuna is installed."""
    import importlib.util

    if importlib.util.find_spec("optuna") is None:
        raise ParameterUnavailable("tune", "mppidock tune needs the 'optuna' package, which "
                                   "is not installed: " + OPTUNA_INSTALL)


class StudyLock(CampaignLock):
    """``STUDY_DIR/tune.lock``: one process at a time works on a study folder."""

    def __init__(self, study_dir) -> None:
        super().__init__(study_dir)
        self.path = Path(study_dir) / LOCK_FILE

    def _locked(self, owner: dict[str, Any]) -> None:
        who = (f"pid {owner.get('pid')} on {owner.get('host')} since {owner.get('started')}"
               if owner else "another process")
        raise ParameterError("out_dir", "{out_dir} {where} is in use: {lock} is held by "
                             "{who}", where=str(self.path.parent), lock=str(self.path),
                             who=who)


class _Pruned(Exception):
    """Raised from a trial's record callback to stop its campaign."""


@dataclass
class StudyOutcome:
    """What :func:`run_study` leaves."""

    study_dir: Path
    study: Any  # optuna.Study
    space: SearchSpace
    interrupted: bool
    ran: int  # trials finished in this call
    best: dict | None  # number, score, values of the best trial (None before any)
    files: dict


def make_storage(storage: str | None, study_dir: Path):
    """Optuna storage: the journal file in ``study_dir`` (default), ``journal:PATH`` for
    another journal file (a shared file system), or an RDB URL (``sqlite:///x.db``,
    ``postgresql://...``)."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if storage is None or storage.startswith("journal:"):
        path = study_dir / JOURNAL_FILE if storage is None else Path(storage[len("journal:"):])
        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    return storage


def _sampler(seed: int, number: int, startup: int):
    import optuna

    s = int(np.random.SeedSequence([seed, number]).generate_state(1)[0])
    return optuna.samplers.TPESampler(seed=s, n_startup_trials=startup)


def _check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low \
            or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ParameterError(name, f"{{{name}}} must be an integer {rng}, got {{got!r}}",
                             got=value)
    return int(value)


def _read_study(study_dir: Path) -> dict:
    return read_format_json(study_dir, STUDY_FILE, FORMAT, "tuning study")


def run_study(space: SearchSpace | None, study_dir: str | os.PathLike, *, trials: int,
              seed: int = 0, storage: str | None = None, study_name: str | None = None,
              pruner: str = "bound", prune_after: int | None = None,
              startup_trials: int = 5, executor: Executor | None = None, workers: int = 1,
              episode_fn: Callable | None = None, resume: bool = False, quiet: bool = False,
              stream=None, enqueue_base: bool = True,
              argv: list[str] | None = None) -> StudyOutcome:
    """Run (or, with ``resume``, continue) a study in ``study_dir`` until it holds
    ``trials`` trials.

    Parameters
    ----------
    space : SearchSpace or None
        Required for a new study; with ``resume`` the stored one is used (a given one must
        equal it).
    trials : int
        Trials the study holds when done (finished or running, all machines together).
    seed : int
        Sampler seed.
    storage : str, optional
        See :func:`make_storage` (default: ``study_dir/journal.log``).
    study_name : str, optional
        Default ``mppidock``.
    pruner : {"bound", "none"}
        ``bound``: stop a trial once it cannot beat the best finished one
        (:func:`~mppidock.tune.objective.best_possible`).
    prune_after : int, optional
        Episodes a trial runs before it may be pruned (default: one per family).
    startup_trials : int
        Random trials before TPE models the results (the enqueued base counts).
    executor, workers
        Where each trial's episodes run (default ``make_executor(workers)``).
    episode_fn : callable, optional
        As for :func:`~mppidock.evaluation.campaign.run_campaign`.
    enqueue_base : bool
        A new study's first trial is the base configuration's own values (when they lie in
        the space).

    Raises
    ------
    ParameterError
        Bad arguments, a folder that holds a study (without ``resume``) or none (with it),
        a space or storage that differs from the stored one. Nothing is written then.
    """
    require_optuna()
    import optuna
    from optuna.trial import Trial, TrialState

    trials = _check_int("trials", trials, 1, MAX_TRIALS)
    seed = _check_int("seed", seed, 0, 2**32 - 1)
    startup_trials = _check_int("startup_trials", startup_trials, 0, MAX_TRIALS)
    if pruner not in PRUNERS:
        raise ParameterError("pruner", "{pruner} must be one of {names}, got {got!r}",
                             names=", ".join(PRUNERS), got=pruner)
    if str(study_dir) == "":
        raise ParameterError("out_dir", "{out_dir} must name a folder, got an empty string")
    study_dir = Path(study_dir)
    from mppidock.bounds import check_out_dir

    check_out_dir("out_dir", study_dir)
    if resume:
        stored = _read_study(study_dir)
        stored_space = parse_space(stored["space"], str(study_dir / STUDY_FILE))
        if space is not None and space.to_dict() != stored_space.to_dict():
            raise ParameterError("space", "{space} differs from the one the study in {where} "
                                 "was started with; continue it without {space}",
                                 where=str(study_dir))
        space = stored_space
        for key, given in (("storage", storage), ("study_name", study_name)):
            if given is not None and given != stored[key]:
                raise ParameterError(key, f"{{{key}}} {{got!r}} differs from the study's "
                                     "{had!r}", got=given, had=stored[key])
        storage, study_name = stored["storage"], stored["study_name"]
        seed, startup_trials = stored["seed"], stored["startup_trials"]
        folder_id = stored["id"]
    else:
        if space is None:
            raise ParameterError("space", "a new study needs a search space ({space})")
        if (study_dir / STUDY_FILE).exists():
            raise ParameterError("out_dir", "{where} already holds a study; continue it with "
                                 "{resume} or choose another {out_dir}", where=str(study_dir))
        study_name = study_name or "mppidock"
        folder_id = uuid.uuid4().hex
    planned = len(space.campaign.scenarios) * space.campaign.episodes
    prune_after = len(space.campaign.scenarios) if prune_after is None else _check_int(
        "prune_after", prune_after, 1)
    duration = space.campaign.duration or space.base_config.sim.duration
    if executor is None:
        executor = make_executor(workers)

    # ---- from here on, files are written
    study_dir.mkdir(parents=True, exist_ok=True)
    lock = StudyLock(study_dir)
    lock.acquire()
    try:
        if not resume:
            write_json(study_dir / STUDY_FILE, {
                "format": FORMAT, "id": folder_id, "study_name": study_name,
                "storage": storage, "seed": seed, "startup_trials": startup_trials,
                "space": space.to_dict(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "argv": argv})
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.create_study(study_name=study_name,
                                    storage=make_storage(storage, study_dir),
                                    direction="maximize", load_if_exists=True,
                                    sampler=_sampler(seed, 0, startup_trials))
        if not resume and enqueue_base and not study.get_trials(deepcopy=False):
            base = space.base_values()
            if base is not None:
                study.enqueue_trial(base, user_attrs={"base": True})
        ran, interrupted = 0, False
        while True:
            all_trials = study.get_trials(deepcopy=False)
            orphan = next((t for t in all_trials if t.state == TrialState.RUNNING
                           and t.user_attrs.get("owner") == folder_id), None)
            if orphan is not None:
                trial = Trial(study, orphan._trial_id)
            else:
                used = sum(t.state != TrialState.WAITING for t in all_trials)
                if used >= trials:
                    break
                with signals.deferred_signals():
                    study.sampler = _sampler(seed, len(all_trials), startup_trials)
                    trial = study.ask()
                    trial.set_user_attr("owner", folder_id)
            done = _run_trial(study, trial, space, study_dir, planned, duration, pruner,
                              prune_after, executor, episode_fn, quiet, stream)
            if done is None:
                interrupted = True
                break
            ran += 1
        from mppidock.tune.report import write_study_report

        files = write_study_report(study, space, study_dir)
        best = files.pop("best", None)
        return StudyOutcome(study_dir, study, space, interrupted, ran, best, files)
    finally:
        lock.release()


def _run_trial(study, trial, space: SearchSpace, study_dir: Path, planned: int,
               duration: float, pruner: str, prune_after: int, executor, episode_fn,
               quiet: bool, stream) -> str | None:
    """Run one trial's campaign and tell the study; its final state, or ``None`` when the
    campaign was interrupted (the trial stays RUNNING, to be taken up again)."""
    from optuna.trial import TrialState

    number = trial.number
    values = {p.name: p.suggest(trial) for p in space.params}
    trial_dir = study_dir / TRIALS_DIR / f"{number:04d}"
    trial.set_user_attr("dir", str(Path(TRIALS_DIR) / f"{number:04d}"))
    try:
        cfg = space.config_for(values, f"trial-{number:04d}")
    except ValueError as exc:  # a combination the configuration rejects (d_crit >= d_warn)
        trial.set_user_attr("error", str(exc))
        study.tell(trial, state=TrialState.FAIL)
        return "FAIL"
    entry = ConfigEntry.of(cfg, f"trial-{number:04d}")
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    best = max((t.value for t in complete), default=-math.inf)
    records: list[dict] = []

    def check(recs) -> None:
        if pruner == "none" or len(recs) < prune_after or len(recs) >= planned:
            return
        bound = best_possible(recs, planned)
        trial.report(bound, step=len(recs))
        if bound < best:
            raise _Pruned

    resume = (trial_dir / CAMPAIGN_FILE).exists()
    if resume:
        records = EpisodeStore(trial_dir / EPISODES_FILE).load()

    def on_record(rec: dict) -> None:
        records.append(rec)
        check(records)

    try:
        if resume:
            check(records)
        if not quiet:
            shown = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                              for k, v in values.items())
            print(f"tune: trial {number}: {shown}", file=stream or __import__("sys").stderr)
        outcome = run_campaign(space.campaign, [entry], trial_dir, executor=executor,
                               episode_fn=episode_fn, resume=resume, quiet=quiet,
                               on_record=on_record, stream=stream)
    except _Pruned:
        s = score_records(records, planned, duration)
        _attrs(trial, s)
        study.tell(trial, state=TrialState.PRUNED)
        return "PRUNED"
    if outcome.interrupted:
        return None
    s = score_records(outcome.records, planned, duration)
    _attrs(trial, s)
    study.tell(trial, s["score"])
    return "COMPLETE"


def _attrs(trial, s: dict) -> None:
    for key in ("successes", "episodes", "planned", "wilson_lower", "median_docked_s",
                "median_thrust_rate_n"):
        trial.set_user_attr(key, s[key])


__all__ = ["FORMAT", "JOURNAL_FILE", "LOCK_FILE", "PRUNERS", "STUDY_FILE", "TRIALS_DIR",
           "StudyOutcome", "make_storage", "require_optuna", "run_study"]
