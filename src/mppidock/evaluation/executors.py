"""Executors by name, and the Ray executor: a campaign's episodes as Ray tasks.

``mppidock eval --executor local`` (the default) runs episodes in this process or in local
worker processes (:mod:`mppidock.evaluation.pool`); ``--executor ray`` runs each episode as
one Ray task (:class:`RayExecutor`), on a local Ray instance started for the campaign, or on
an existing cluster (``--address``). Both obey the contract of
:class:`~mppidock.evaluation.pool.Executor`: a task runs ``execute_episode(episode_fn,
task.spec)``, its spec carries the episode's seed, so the records, and the summary built from
them, do not depend on where the episodes ran (docs/scaling.md).

Ray is an optional extra (``pip install 'mppidock[ray]'``); without it ``--executor ray``
fails with :class:`~mppidock.errors.ParameterUnavailable` (exit 1, one line) before anything
is written.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Sequence

from mppidock.errors import ParameterError, ParameterUnavailable
from mppidock.evaluation import EXECUTORS  # noqa: F401  (re-exported: the --executor choices)
from mppidock.evaluation.params import Task
from mppidock.evaluation.pool import (
    TICK_S,
    WORKER_DIED,
    WORKER_THREAD_ENV,
    EpisodeFn,
    Executor,
    OnResult,
    Tick,
    WorkerStartupError,
    check_workers,
    error_result,
    execute_episode,
    make_executor,
    single_threaded_children,
)

RAY_INSTALL = "pip install 'mppidock[ray]' (or: pip install 'ray>=2.9')"


def ray_available() -> bool:
    """Whether the ``ray`` package can be imported (without importing it)."""
    return importlib.util.find_spec("ray") is not None


def require_ray(field: str = "executor") -> None:
    """:class:`ParameterUnavailable` naming ``field`` unless Ray is installed."""
    if not ray_available():
        raise ParameterUnavailable(field, "{executor} ray needs the 'ray' package, which is "
                                   "not installed: " + RAY_INSTALL)


def _ray_episode(episode_fn: EpisodeFn, spec) -> dict:
    """The body of one Ray task: the same call as every other executor's."""
    return execute_episode(episode_fn, spec)


class RayExecutor(Executor):
    """Each episode a Ray task (``num_cpus`` = the configuration's ``mppi.threads``).

    Parameters
    ----------
    workers : int or None
        Episodes in flight at once. On a local Ray instance started here it is also the
        instance's CPU count (default ``os.cpu_count()``); on an existing cluster
        (``address``) the default is the cluster's CPU count.
    address : str or None
        ``ray.init(address=...)`` of an existing cluster (``"auto"``, ``"ray://host:10001"``,
        ``"host:6379"``); ``None`` starts a local instance and shuts it down in
        :meth:`close`.

    A task whose worker dies or fails (``max_retries=1``, ``retry_exceptions``: an episode's
    own exception is already its ``error`` record) is re-run once by Ray; when it fails again
    it is recorded as ``error`` ("worker process died ...") if some task already finished,
    else :class:`~mppidock.evaluation.pool.WorkerStartupError` stops the campaign (the
    cluster cannot run episodes: mppidock missing on its nodes, say). On an interrupt the
    tasks in flight are cancelled. Workers run single-threaded numerics
    (:data:`~mppidock.evaluation.pool.WORKER_THREAD_ENV`, where unset), as the process
    pool's do.
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        require_ray()
        if workers is not None:
            workers = check_workers(workers)
        if address is not None and (not isinstance(address, str) or not address.strip()):
            raise ParameterError("address", "{address} must name a Ray cluster (host:port, "
                                 "ray://host:port or auto), got {got!r}", got=address)
        self._requested = workers
        self.workers = workers or (os.cpu_count() or 1)
        self.address = address
        self._started = False  # ray.init called here (and so shut down in close)

    def check(self, episode_fn: EpisodeFn) -> None:
        import ray.cloudpickle as cloudpickle

        try:
            cloudpickle.dumps(episode_fn)
        except Exception as exc:  # noqa: BLE001 - whatever cannot travel to a Ray worker
            raise ParameterError("episode_fn", "the episode function ({episode_fn}) cannot "
                                 "be sent to Ray workers ({why})", why=str(exc)) from None

    def start(self, numba_threads: int = 1) -> None:
        """Connect to the cluster (or start the local instance) unless connected already."""
        import ray

        if ray.is_initialized():
            return
        env = {k: ("1" if k != "NUMBA_NUM_THREADS" else str(numba_threads))
               for k in WORKER_THREAD_ENV if k not in os.environ}
        kwargs = dict(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
        try:
            if self.address is None:
                with single_threaded_children(numba_threads):
                    ray.init(num_cpus=self.workers, **kwargs)
            else:
                # a cluster's workers do not inherit this environment: pass it along
                ray.init(address=self.address, runtime_env={"env_vars": env} if env else None,
                         **kwargs)
        except Exception as exc:  # noqa: BLE001 - no cluster there, a version mismatch...
            raise WorkerStartupError(f"cannot start or reach Ray ({type(exc).__name__}: "
                                     f"{exc})") from None
        self._started = True
        if self.address is not None and self._requested is None:
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def close(self) -> None:
        """Shut down the Ray connection this executor opened (idempotent)."""
        if self._started:
            import ray

            ray.shutdown()
            self._started = False

    def run(self, tasks: Sequence[Task], episode_fn: EpisodeFn, on_result: OnResult,
            tick: Tick) -> None:
        import ray

        if not tasks:
            return
        threads = {id(t): _threads(t) for t in tasks}
        self.start(max(threads.values()))
        # execute_episode turns an episode's exception into its record, so what reaches Ray
        # is the worker's (it died, or could not load the function or the spec): run once more
        remote = ray.remote(max_retries=1, retry_exceptions=True)(_ray_episode)
        fn_ref = ray.put(episode_fn)
        pending = list(tasks)
        pending.reverse()  # pop() takes them in plan order
        running: dict = {}  # ObjectRef -> Task
        finished = 0
        try:
            while pending or running:
                while pending and len(running) < self.workers:
                    task = pending.pop()
                    ref = remote.options(num_cpus=threads[id(task)]).remote(fn_ref, task.spec)
                    running[ref] = task
                ready, _ = ray.wait(list(running), num_returns=1, timeout=TICK_S)
                tick()
                for ref in ready:
                    task = running.pop(ref)
                    try:
                        result = ray.get(ref)
                    except (ray.exceptions.RayError, OSError) as exc:
                        if not finished:
                            raise WorkerStartupError(
                                f"Ray workers cannot run episodes ({_last_line(exc)})"
                            ) from None
                        result = error_result(task.spec, f"{WORKER_DIED} (Ray: "
                                                         f"{type(exc).__name__})")
                    finished += 1
                    on_result(task, result)
        finally:
            for ref in running:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - best effort: the task may have finished
                    pass


def _last_line(exc: BaseException) -> str:
    """The last line of a (remote) error: its cause, without Ray's traceback."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[-1] if lines else type(exc).__name__


def _threads(task: Task) -> int:
    try:
        return max(1, int(task.spec.config.mppi.threads))
    except AttributeError:
        return 1


def build_executor(kind: str, workers: int | None, address: str | None = None) -> Executor:
    """The executor ``--executor kind`` names: ``local`` is
    :func:`~mppidock.evaluation.pool.make_executor` (serial for one worker, else worker
    processes), ``ray`` a :class:`RayExecutor` (``address`` only with ``ray``)."""
    if kind not in EXECUTORS:
        raise ParameterError("executor", "{executor} must be one of {names}, got {got!r}",
                             names=", ".join(EXECUTORS), got=kind)
    if kind == "local":
        if address is not None:
            raise ParameterError("address", "{address} names a Ray cluster; it needs "
                                 "{executor} ray")
        return make_executor(workers or (os.cpu_count() or 1))
    return RayExecutor(workers, address)


def close_executor(executor: Executor) -> None:
    """Release what an executor holds beyond a run (a Ray connection it opened)."""
    close = getattr(executor, "close", None)
    if close is not None:
        close()


__all__ = ["EXECUTORS", "RAY_INSTALL", "RayExecutor", "build_executor", "close_executor",
           "ray_available", "require_ray"]
