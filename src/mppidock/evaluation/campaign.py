"""Monte Carlo evaluation campaigns: plan, run on an executor, record, resume.

A campaign is a set of configurations x scenario families x ``episodes`` indices. Its
directory holds::

    campaign.json     parameters, configurations (effective, as dicts), sessions
    episodes.jsonl    one complete JSON line per finished episode (append-only, fsync'd)
    episodes.csv      regenerated from episodes.jsonl at the end of every session
    summary.json/.md/.png, failures.txt   likewise (see :mod:`mppidock.evaluation.report`)

:func:`run_campaign` ties the parts together: :mod:`~mppidock.evaluation.params`
(parameters and planning), :mod:`~mppidock.evaluation.store` (the record),
:mod:`~mppidock.evaluation.pool` (where episodes run), :mod:`~mppidock.evaluation.progress`
and :mod:`~mppidock.evaluation.report`. The names those modules export that callers of this
module used are re-exported here.

The episode function is a parameter (default
:func:`mppidock.evaluation.missions.run_family_episode`: :func:`mppidock.sim.episode.run_episode`,
or a whole mission for the ``mission`` family); it
takes an :class:`~mppidock.sim.episode.EpisodeSpec` and returns an ``EpisodeResult`` (or a
metrics dict). It must be a module-level function so that worker processes can import it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mppidock.errors import ParameterError
from mppidock.evaluation.lock import LOCK_FILE, CampaignLock
from mppidock.evaluation.params import (
    DEFAULT_EPISODES,
    FORMAT,
    CampaignParams,
    ConfigEntry,
    Task,
    campaign_header,
    check_entries,
    draw_disturbance,
    plain,
    plan_campaign,
)
from mppidock.evaluation.pool import (
    WORKER_THREAD_ENV,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    WorkerStartupError,
    check_metrics,
    check_workers,
    error_metrics,
    execute_episode,
    make_executor,
)
from mppidock.evaluation.progress import Progress
from mppidock.evaluation.report import build_summary, failure_commands, write_reports
from mppidock.evaluation.store import (
    CAMPAIGN_FILE,
    EPISODES_FILE,
    EpisodeStore,
    check_records,
    check_resume,
    make_record,
    read_campaign,
)
from mppidock.io import write_json
from mppidock.signals import check_interrupt
from mppidock.sim.backends import BACKENDS
from mppidock.sim.spec import EpisodeSpec, check_spec

# check_spec's field -> the campaign parameter it comes from
_SPEC_FIELDS = {"current_speed": "current", "wind_force": "wind", "config": "configs"}


def check_tasks(tasks: Sequence[Task]) -> None:
    """Every planned episode's spec checked as ``mppidock run`` checks its own
    (:func:`~mppidock.sim.spec.check_spec`: bounds, the current and wind against each
    configuration's vessel, the duration against its ``sim.dt``, its controller threads);
    a ``ParameterError`` names the campaign parameter (``current``, ``wind``,
    ``duration``, ``configs``, ...) and the configuration."""
    for task in tasks:
        try:
            check_spec(task.spec)
        except ParameterError as exc:
            field = _SPEC_FIELDS.get(exc.field, exc.field)
            template = exc.template
            for old, new in _SPEC_FIELDS.items():
                template = template.replace(f"{{{old}}}", f"{{{new}}}")
            raise ParameterError(field, template + " (configuration {cfg!r})",
                                 **{**exc.values, "cfg": task.config}) from None


@dataclass
class CampaignOutcome:
    """What :func:`run_campaign` leaves: paths, the summary and the records."""

    out_dir: Path
    summary: dict
    records: list[dict]
    tasks: list[Task]
    configs: tuple[ConfigEntry, ...]
    params: CampaignParams
    interrupted: bool
    ran: int  # episodes run in this session
    failures: list[tuple[dict, str]] = field(default_factory=list)  # (record, re-run command)


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def run_campaign(params: CampaignParams, configs: Sequence[ConfigEntry],
                 out_dir: str | os.PathLike, *, workers: int = 1,
                 episode_fn: Callable[[EpisodeSpec], Any] | None = None, resume: bool = False,
                 quiet: bool = False, argv: list[str] | None = None,
                 on_record: Callable[[dict], None] | None = None,
                 stream=None, executor: Executor | None = None) -> CampaignOutcome:
    """Run (or, with ``resume``, continue) a campaign into ``out_dir``.

    Parameters
    ----------
    params : CampaignParams
    configs : sequence of ConfigEntry
        Compared side by side on the same starts; names must be unique.
    out_dir : path
        Campaign directory. Without ``resume`` it must not hold a campaign yet.
    workers : int
        Worker processes (>= 1) when no ``executor`` is given: ``1`` runs episodes in this
        process (:class:`SerialExecutor`), more a :class:`ProcessExecutor` of
        ``min(workers, episodes to run)`` processes.
    episode_fn : callable, optional
        ``EpisodeSpec -> EpisodeResult | dict`` (default ``run_family_episode``: ``run_episode``,
        a mission for the ``mission`` family); module-level.
    resume : bool
        Continue the campaign in ``out_dir``: parameters and configurations must match
        ``campaign.json``; recorded episodes are not re-run.
    quiet : bool
        No progress line.
    argv : list of str, optional
        Command line for the provenance.
    on_record : callable, optional
        Called with each record once it is safely in ``episodes.jsonl``.
    stream : file, optional
        Progress stream (default ``sys.stderr``).
    executor : Executor, optional
        Where the episodes run (overrides ``workers``); see
        :class:`~mppidock.evaluation.pool.Executor`.

    Returns
    -------
    CampaignOutcome
        ``interrupted`` is True after Ctrl-C (``KeyboardInterrupt``): the finished episodes
        are kept and every report is written from them.

    Raises
    ------
    ParameterError
        Bad parameters (``.field`` names it: ``workers``, ``configs``, ``out_dir``,
        ``resume``, ``episode_fn`` or a :class:`CampaignParams` field), duplicate
        configuration names, ``out_dir`` already holds a campaign (without ``resume``) or
        none (with it), or parameters that do not match it. Nothing is written then.
    WorkerStartupError
        Workers cannot start; the finished episodes are kept and the reports written.
    """
    from mppidock.bounds import check_out_dir

    workers = check_workers(workers)
    configs = check_entries(configs)
    if str(out_dir) == "":
        raise ParameterError("out_dir", "{out_dir} must name a folder, got an empty string")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ParameterError("out_dir", "{out_dir} {where} exists and is not a directory",
                             where=str(out_dir))
    check_out_dir("out_dir", out_dir)
    tasks = plan_campaign(params, configs)
    check_tasks(tasks)
    header = campaign_header(params, configs)
    store = EpisodeStore(out_dir / EPISODES_FILE)
    if episode_fn is None:  # run_episode, or run_mission for the mission family
        from mppidock.evaluation.missions import run_family_episode as episode_fn
    lock = CampaignLock(out_dir)
    if resume:
        stored = read_campaign(out_dir)
        check_resume(stored, header, out_dir)
        lock.acquire()  # before reading the records: nobody else appends to them now
    try:
        if resume:
            done = check_records(store.load(), tasks, store.path)
            sessions = list(stored.get("sessions", []))
            created = stored.get("created")
        else:
            _check_new(out_dir, store)
            done, sessions = {}, []
            created = _now()
        todo = [t for t in tasks if t.key not in done]
        recorded_before = len(done)
        if executor is None:
            executor = make_executor(max(1, min(workers, len(todo))))
        executor.check(episode_fn)
        if not resume:
            # ---- from here on, files are written
            out_dir.mkdir(parents=True, exist_ok=True)
            lock.acquire()
            _check_new(out_dir, store)  # another process may have begun one meanwhile
        return _run_locked(params, configs, out_dir, tasks, header, store, done, sessions,
                           created, todo, recorded_before, executor, episode_fn, resume,
                           quiet, argv, on_record, stream)
    finally:
        lock.release()


def _check_new(out_dir: Path, store: EpisodeStore) -> None:
    if (out_dir / CAMPAIGN_FILE).exists() or store.path.exists():
        raise ParameterError("out_dir", "{where} already holds a campaign; continue it "
                             "with {resume} or choose another {out_dir}",
                             where=str(out_dir))


def _run_locked(params, configs, out_dir, tasks, header, store, done, sessions, created,
                todo, recorded_before, executor, episode_fn, resume, quiet, argv, on_record,
                stream) -> CampaignOutcome:
    """run_campaign's part that writes, holding the campaign's lock."""
    header = {**header, "created": created, "sessions": sessions}
    if not resume:
        write_json(out_dir / CAMPAIGN_FILE, header)
    progress = Progress(len(tasks), len(done),
                        sum(bool(r["metrics"].get("success")) for r in done.values()),
                        stream, enabled=not quiet)
    session = {"started": _now(), "executor": executor.name, "workers": executor.workers,
               "episodes_run": 0, "interrupted": False}
    t0 = time.monotonic()

    def deliver(task: Task, result: Mapping[str, Any]) -> None:
        rec = make_record(task, result)
        store.append(rec)
        done[task.key] = rec
        progress.update(bool(rec["metrics"].get("success")))
        if on_record is not None:
            on_record(rec)
        check_interrupt()  # the record is kept; a pending stop request ends the session

    def tick() -> None:
        check_interrupt()  # an interrupt Python swallowed in a finalizer still stops
        progress.show()

    interrupted = False
    startup_error: WorkerStartupError | None = None
    try:
        progress.show(force=True)
        executor.run(todo, episode_fn, deliver, tick)
    except KeyboardInterrupt:
        interrupted = True
    except WorkerStartupError as exc:
        interrupted, startup_error = True, exc
    finally:
        store.close()
        progress.close()

    # The record decides what is done: a Ctrl-C between a record's write and the bookkeeping
    # above must not leave a summary that lacks an episode episodes.jsonl holds.
    done = check_records(store.load(), tasks, store.path)
    session["episodes_run"] = len(done) - recorded_before
    session["wall_time_s"] = time.monotonic() - t0
    session["interrupted"] = interrupted
    sessions.append(session)
    header["sessions"] = sessions
    write_json(out_dir / CAMPAIGN_FILE, header)
    order = {t.key: i for i, t in enumerate(tasks)}
    records = sorted(done.values(),
                     key=lambda r: order[(r["config"], r["scenario"], r["index"])])
    summary = build_summary(params, configs, tasks, records, sessions, argv)
    from mppidock.evaluation.missions import write_mission_files

    write_mission_files(out_dir, records, configs)  # the mission family's replay files
    failures = failure_commands(records, configs, params, out_dir)
    write_reports(out_dir, summary, records, configs, failures)
    if startup_error is not None:
        raise startup_error
    return CampaignOutcome(out_dir, summary, records, tasks, configs, params, interrupted,
                           session["episodes_run"], failures)


__all__ = [
    "BACKENDS", "CAMPAIGN_FILE", "DEFAULT_EPISODES", "EPISODES_FILE", "FORMAT", "LOCK_FILE",
    "WORKER_THREAD_ENV",
    "CampaignOutcome", "CampaignParams", "ConfigEntry", "EpisodeStore", "Executor",
    "ProcessExecutor", "SerialExecutor", "Task", "WorkerStartupError",
    "campaign_header", "check_metrics", "draw_disturbance", "error_metrics",
    "check_tasks", "execute_episode", "make_executor", "plain", "plan_campaign",
    "read_campaign",
    "run_campaign",
]
