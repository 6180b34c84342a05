"""Run benchmark sweeps through any ``concurrent.futures.Executor``.

A sweep is a list of :class:`EpisodeTask` (scenario, planner, episode index,
sensing, planner options). Tasks are grouped into chunks that share one
policy instance (reset between episodes) and submitted to an executor: a
``ProcessPoolExecutor`` by default, a Dask ``distributed`` executor with
:func:`dask_executor`, or any other ``Executor`` (a thread pool, a custom
one). Episodes are deterministic in (scenario, planner, options, sensing,
index), so every executor gives the same rows apart from wall-clock timings
(``plan_ms_*``); the rows come back in task order whatever the completion
order.
"""

from __future__ import annotations

import ctypes
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from contextlib import AbstractContextManager, contextmanager, suppress
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sqpnav.errors import ConfigError
from sqpnav.sim.metrics import aggregate, episode_metrics
from sqpnav.sim.planners import make_policy
from sqpnav.sim.scenarios import Scenario
from sqpnav.sim.sensing import SensingConfig
from sqpnav.sim.world import EpisodeLog, run_episode

__all__ = [
    "TIMING_FIELDS",
    "EpisodeTask",
    "dask_executor",
    "make_tasks",
    "restore_step_times",
    "run_sweep",
    "run_tasks_chunk",
    "step_times",
    "summarize",
    "worker_init",
]

#: Row fields that depend on wall-clock time (excluded from determinism checks).
TIMING_FIELDS = (
    "plan_ms_median",
    "plan_ms_p95",
    "plan_ms_max",
    "plan_cpu_ms_median",
    "plan_cpu_ms_p95",
    "plan_cpu_ms_max",
)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run: ``scenario`` episode ``index`` with ``planner``.

    With ``record_dir``, ``recorder(task, policy)`` runs the episode and also
    writes it there (e.g. :func:`sqpnav.ros.record.record_task`, a ROS 2 MCAP
    file; needs ``sqpnav[ros]``): the simulator does not depend on its recorders.
    """

    scenario: Scenario
    planner: str
    index: int
    sensing: SensingConfig = field(default_factory=SensingConfig)
    planner_options: tuple[tuple[str, Any], ...] = ()
    record_dir: str | None = None
    recorder: Callable[[EpisodeTask, Any], EpisodeLog] | None = None

    @property
    def group(self) -> tuple[Any, ...]:
        """Tasks with the same group can share a policy instance."""
        return (self.scenario, self.planner, self.sensing, self.planner_options)


def make_tasks(
    scenarios: Sequence[Scenario],
    planners: Sequence[str],
    episodes: int,
    seed_offset: int = 0,
    sensing: SensingConfig | None = None,
    planner_options: dict[str, dict[str, Any]] | None = None,
    record_dir: str | None = None,
    recorder: Callable[[EpisodeTask, Any], EpisodeLog] | None = None,
) -> list[EpisodeTask]:
    """Every (scenario, planner, episode) combination; episode indices start at ``seed_offset``.

    ``record_dir``: write every episode there with ``recorder`` (a module-level
    function ``(task, policy) -> EpisodeLog``, e.g.
    :func:`sqpnav.ros.record.record_task` for ROS 2 MCAP files, docs/ros2.md).
    """
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if record_dir is not None and recorder is None:
        raise ConfigError("record_dir needs a recorder, e.g. sqpnav.ros.record.record_task")
    sens = sensing if sensing is not None else SensingConfig()
    opts = planner_options or {}
    return [
        EpisodeTask(
            sc,
            p,
            seed_offset + i,
            sens,
            tuple(sorted(opts.get(p, {}).items())),
            record_dir,
            recorder if record_dir is not None else None,
        )
        for sc in scenarios
        for p in planners
        for i in range(episodes)
    ]


def run_tasks_chunk(tasks: Sequence[EpisodeTask]) -> list[dict[str, Any]]:
    """Run a chunk of tasks sharing a group; returns one row per task (with ``_plan_ms``)."""
    rows: list[dict[str, Any]] = []
    policy = None
    group = None
    for t in tasks:
        if policy is None or t.group != group:
            policy = make_policy(t.planner, t.scenario, dict(t.planner_options))
            group = t.group
        if t.record_dir is None or t.recorder is None:
            log = run_episode(t.scenario, t.index, policy, t.sensing)
        else:
            log = t.recorder(t, policy)
        row: dict[str, Any] = {
            "planner": t.planner,
            "scenario": t.scenario.name,
            "humans": t.scenario.humans,
            "episode": t.index,
            "seed": t.scenario.seed(t.index),
        }
        row.update(episode_metrics(log))
        row["_plan_ms"] = log.plan_ms.tolist()
        row["_plan_cpu_ms"] = log.plan_cpu_ms.tolist()
        rows.append(row)
    return rows


def _chunks(tasks: Sequence[EpisodeTask], size: int) -> list[list[int]]:
    """Index chunks of at most ``size`` consecutive tasks of one group."""
    out: list[list[int]] = []
    cur: list[int] = []
    for i, t in enumerate(tasks):
        if cur and (len(cur) >= size or tasks[cur[0]].group != t.group):
            out.append(cur)
            cur = []
        cur.append(i)
    if cur:
        out.append(cur)
    return out


@contextmanager
def dask_executor(address: str) -> Any:
    """A ``concurrent.futures`` executor on a Dask ``distributed`` scheduler at ``address``."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ConfigError("--scheduler needs dask.distributed: pip install 'sqpnav[dask]'") from exc
    client = Client(address)
    try:
        yield client.get_executor()
    finally:
        client.close()


def run_sweep(
    tasks: Sequence[EpisodeTask],
    executor: Executor | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    on_rows: Callable[[list[int], list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``tasks`` and return their rows in task order.

    Parameters
    ----------
    tasks : sequence of EpisodeTask
    executor : Executor, optional
        Where to run; default a ``ProcessPoolExecutor(workers)``. With
        ``workers=1`` and no executor, tasks run in this process.
    workers : int, optional
        Process-pool size (default: ``os.cpu_count()``).
    chunk_size : int, optional
        Episodes per submitted job (default: about 8 jobs per worker, at
        most 25 episodes).
    progress : callable, optional
        Called with the number of episodes finished by each completed chunk.
    on_rows : callable, optional
        Called as ``on_rows(indices, rows)`` when a chunk completes, with the
        task indices and their rows (e.g. to save the results as they come).

    Notes
    -----
    The workers of the default pool die with this process: on Linux each sets
    ``PR_SET_PDEATHSIG`` (SIGKILL when the parent dies, even by SIGKILL), and
    every worker also watches its parent's pid (:func:`worker_init`). They
    ignore SIGINT: on Ctrl-C this process cancels the pending chunks, kills the
    workers and re-raises ``KeyboardInterrupt`` (the rows passed to ``on_rows``
    so far are the completed ones).
    """
    tasks = list(tasks)
    if not tasks:
        return []
    if workers is not None and workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    n_workers = workers or 2
    size = chunk_size or max(1, min(25, math.ceil(len(tasks) / (8 * n_workers))))
    chunks = _chunks(tasks, size)
    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    if executor is None and workers == 1:
        for idx in chunks:
            done = run_tasks_chunk([tasks[i] for i in idx])
            for i, r in zip(idx, done, strict=True):
                rows[i] = r
            if on_rows:
                on_rows(list(idx), done)
            if progress:
                progress(len(idx))
        return [r for r in rows if r is not None]
    ctx: AbstractContextManager[Executor]
    ctx = _pool(workers) if executor is None else _borrowed(executor)
    with ctx as ex:
        futures: dict[Future[list[dict[str, Any]]], list[int]] = {
            ex.submit(run_tasks_chunk, [tasks[i] for i in idx]): idx for idx in chunks
        }
        for fut in as_completed(futures):
            idx = futures[fut]
            done = fut.result()
            for i, r in zip(idx, done, strict=True):
                rows[i] = r
            if on_rows:
                on_rows(list(idx), done)
            if progress:
                progress(len(idx))
    return [r for r in rows if r is not None]


#: Linux prctl option: the signal a process gets when its parent dies
_PR_SET_PDEATHSIG = 1


def worker_init(parent_pid: int) -> None:
    """Initializer of the sweep's pool workers: die with the parent, leave Ctrl-C to it.

    On Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through ctypes) makes the
    kernel kill the worker when the parent dies, however it dies; a daemon
    thread also checks every 0.5 s that ``os.getppid()`` is still
    ``parent_pid`` (other platforms, and a parent that died before the prctl).
    SIGINT is ignored: the parent handles Ctrl-C and stops the pool.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    if os.getppid() != parent_pid:  # the parent is already gone
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="sqpnav-parent-watch", daemon=True).start()


@contextmanager
def _pool(workers: int | None) -> Any:
    """A process pool whose workers die with this process, stopped at once on Ctrl-C."""
    pool = ProcessPoolExecutor(
        max_workers=workers, initializer=worker_init, initargs=(os.getpid(),)
    )
    try:
        yield pool
    except BaseException:
        # KeyboardInterrupt (or any error): do not wait for the running chunks
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with suppress(Exception):
                proc.kill()
        raise
    else:
        pool.shutdown(wait=True)


@contextmanager
def _borrowed(executor: Executor) -> Any:
    yield executor


def summarize(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Aggregate rows per (planner, scenario, humans) with CIs, in first-seen order."""
    groups: dict[tuple[str, str, int], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["planner"], r["scenario"], r["humans"]), []).append(r)
    out = []
    for (planner, scenario, humans), grp in groups.items():
        s = {"planner": planner, "scenario": scenario, "humans": humans}
        wall = [np.asarray(r.get("_plan_ms", []), dtype=np.float64) for r in grp]
        cpu = (
            [np.asarray(r["_plan_cpu_ms"], dtype=np.float64) for r in grp]
            if all("_plan_cpu_ms" in r for r in grp)
            else None
        )
        s.update(aggregate(grp, wall, cpu))
        out.append(s)
    return out


#: the per-step time arrays a row carries (private field) and their key in a saved report
_STEP_TIMES = (("_plan_ms", "plan_ms"), ("_plan_cpu_ms", "plan_cpu_ms"))


def step_times(rows: Sequence[dict[str, Any]]) -> dict[str, list[list[Any]]]:
    """The rows' per-step plan times for a saved report, aligned with the rows.

    Parameters
    ----------
    rows : sequence of dict
        Episode rows from :func:`run_sweep` (their private ``_plan_ms`` and
        ``_plan_cpu_ms`` lists; missing ones saved as empty).

    Returns
    -------
    dict
        ``{"plan_ms": [...], "plan_cpu_ms": [...]}``: one list of step times
        [ms] per row (wall and CPU time); non-finite values as ``None``.
    """
    return {
        key: [[v if math.isfinite(v) else None for v in r.get(priv, [])] for r in rows]
        for priv, key in _STEP_TIMES
    }


def restore_step_times(rows: Sequence[dict[str, Any]], report: dict[str, Any]) -> None:
    """Put a saved report's per-step times (:func:`step_times`) back on its rows.

    ``None`` becomes NaN. A report without ``plan_cpu_ms`` (written before the
    CPU time was recorded) leaves the rows without it, so :func:`summarize`
    pools the rows' own CPU medians instead. The rows are updated in place.

    Parameters
    ----------
    rows : sequence of dict
        The report's episode rows, in its order.
    report : dict
        The saved report (keys ``plan_ms`` / ``plan_cpu_ms``, each aligned with
        the rows when present).
    """
    for priv, key in _STEP_TIMES:
        saved = report.get(key)
        if not isinstance(saved, list):
            continue
        for r, ms in zip(rows, saved, strict=False):
            r[priv] = [math.nan if v is None else float(v) for v in (ms or [])]


def public_rows(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without private fields (``_plan_ms``), non-finite floats as ``None`` (for JSON)."""
    out = []
    for r in rows:
        clean: dict[str, Any] = {}
        for k, v in r.items():
            if k.startswith("_"):
                continue
            if isinstance(v, float) and not math.isfinite(v):
                v = None
            clean[k] = v
        out.append(clean)
    return out
