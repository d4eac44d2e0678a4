"""Where units of work run: in this process, in a pool of worker processes, or on a Ray cluster.

A unit is a call ``fn(*args)`` of a picklable top-level function whose result depends only on
its arguments (one (agent, trial) of ``pile eval``, one scene of ``pile label``). The driver
(the calling process) receives each result once, as units finish, and is the only writer of
the run's files; so a backend never changes what a run writes, only how fast.

- ``"process"``: ``workers`` spawned processes (``concurrent.futures``), or this process when
  ``workers == 1``. A worker that dies breaks the pool: the units it failed run again in a
  new one (at most ``RAY_MAX_RETRIES`` times each, as on Ray).
- ``"ray"``: Ray tasks (``pip install -e .[ray]``) on the cluster at ``address``, or on a
  local cluster of ``workers`` CPUs started and stopped here. A task whose worker process
  dies (killed, out of memory, a lost node) is run again by Ray (``max_retries``), so a unit
  is never lost, and since the driver takes one result per unit, never doubled.

Worker processes of both pools, and units run in this process, limit themselves to one
thread per library (BLAS/OpenMP, OpenCV, torch, lavapipe's rasteriser;
:func:`pile_task.runtime.limit_threads`), so that a unit computes the same bits wherever it
runs. Each worker keeps its simulator session between units
(:func:`cached_session`): an episode rebuilds its scene on reset anyway, so reusing the
session (renderer, compiled shaders, motion planner) changes nothing but the start-up time.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from pile_task.runtime import THREAD_ENV_VARS, freeze_long_lived_objects, limit_threads

__all__ = ["BACKENDS", "cached_session", "close_cached_session", "run_units", "check_backend", "worker_init",
           "ray_init_kwargs", "ray_py_modules"]

BACKENDS: tuple[str, ...] = ("process", "ray")

log = logging.getLogger(__name__)

#: Ray retries of a unit whose worker process died.
RAY_MAX_RETRIES = 3


_SESSION: tuple[Any, Any] | None = None  # (key, session) of this process


def cached_session(factory: Callable[[Any], Any], args: Any, key: tuple) -> Any:
    """This process's session for ``key``: built by ``factory(args)`` on first use and kept
    for the next unit with the same key; a unit with another key closes it and builds anew."""
    global _SESSION
    if _SESSION is not None and _SESSION[0] == key:
        return _SESSION[1]
    close_cached_session()
    session = factory(args)
    _SESSION = (key, session)
    if os.environ.get("OMP_NUM_THREADS") == "1":
        # one thread was asked for (workers, the pile command): OpenCV and torch, imported
        # while building, keep their own counts otherwise
        limit_threads(1)
    freeze_long_lived_objects()  # the session's objects live as long as the process
    return session


def close_cached_session() -> None:
    """Close this process's cached session, if any."""
    global _SESSION
    if _SESSION is not None:
        _, session = _SESSION
        _SESSION = None
        session.close()


def check_backend(backend: str, address: str | None = None) -> None:
    """Raise ValueError for an unknown backend or an address without Ray, and
    :class:`~pile_task.extras.MissingExtraError` (with the install line) when Ray is asked
    for but not installed."""
    if backend not in BACKENDS:
        raise ValueError(f"expected a backend in {BACKENDS}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address is for --backend ray, got backend {backend!r}")
    if backend == "ray":
        from pile_task.extras import require_extra

        require_extra("ray", "--backend ray")


def _pin_workers(n: int) -> bool:
    """Whether a pool of ``n`` workers pins each to a core of its own: when there are no
    more workers than cores this process may use (and ``PILE_PIN_WORKERS`` is not ``0``).
    Workers side by side lose less of their speed pinned than unpinned
    (docs/experiments/speed.md)."""
    if os.environ.get("PILE_PIN_WORKERS", "1") == "0" or not hasattr(os, "sched_setaffinity"):
        return False
    return n <= len(os.sched_getaffinity(0))


#: How often a pool worker looks whether the process that started it is still there, s.
PARENT_POLL_S = 0.5


def _exit_with_parent(poll_s: float = PARENT_POLL_S) -> None:
    """End this worker as soon as its parent is gone: a driver killed outright (SIGKILL, out of
    memory) cannot shut its pool down, and a worker left behind would go on writing attempt
    logs into the run folder while a resumed run writes the same units."""
    import threading
    import time

    # The pool's own process, known from the spawn: a driver already gone when this runs
    # leaves os.getppid() pointing at the new parent.
    started_by = multiprocessing.parent_process()
    parent = started_by.pid if started_by is not None else os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def worker_init(counter=None) -> None:
    """Initializer of a pool worker: one thread per library (:func:`pile_task.runtime.limit_threads`),
    an end when its parent ends (:func:`_exit_with_parent`) and, given the shared ``counter``, a
    core of its own (the next free one)."""
    limit_threads(1)
    _exit_with_parent()
    if counter is not None:  # the next free core, in the order the workers start
        with counter.get_lock():
            index = counter.value
            counter.value += 1
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[index % len(cores)]})


def run_units(fn: Callable[..., Any], units: Sequence[tuple], *, workers: int = 1,
              backend: str = "process", address: str | None = None, py_modules: Sequence[str] = (),
              ) -> Iterator[tuple[int, Any, BaseException | None]]:
    """Run ``fn(*units[i])`` for every i; yield ``(i, result, None)`` or ``(i, None, error)``
    as units finish (in any order).

    Errors raised by ``fn`` are yielded, not raised, so one failed unit does not stop the
    others.

    Parameters
    ----------
    fn : callable
        A picklable top-level function.
    units : sequence of tuple
        The arguments of each call.
    workers : int
        Worker processes (1: this process) or, on a local Ray cluster, its CPUs.
    backend : str
        One of :data:`BACKENDS`.
    address : str, optional
        A running Ray cluster's address (``backend="ray"`` only).
    py_modules : sequence of str
        Modules the units import that the Ray workers may not have (a user's agent module):
        their top-level package, or single file, travels with the tasks in Ray's runtime
        environment. Pool workers import them from this machine.

    Raises
    ------
    ValueError
        An unknown backend, an address without Ray, or ``workers < 1``.
    ImportError
        Ray asked for but not installed.
    """
    check_backend(backend, address)
    if int(workers) < 1:
        raise ValueError(f"expected workers >= 1, got {workers}")
    if not units:
        return
    if backend == "ray":
        yield from _run_ray(fn, units, int(workers), address, py_modules)
    elif int(workers) == 1 or len(units) == 1:
        limit_threads(1)  # as a worker runs its units (pile_task.runtime)
        for i, unit in enumerate(units):
            try:
                yield i, fn(*unit), None
            except Exception as err:  # keep the other units; the caller reports
                yield i, None, err
    else:
        yield from _run_pool(fn, units, int(workers))


def _pool_unit(fn: Callable[..., Any], *unit) -> Any:
    """``fn(*unit)`` in a pool worker; an exception that cannot make the trip back comes back
    as a RuntimeError with its text and traceback.

    Such an exception (one whose ``__init__`` takes other arguments than it passes on fails to
    unpickle) would break the pool: the unit would be taken for a dead worker and run again,
    and every unit still in the pool would be lost with it."""
    import pickle
    import traceback

    try:
        return fn(*unit)
    except Exception as err:
        try:
            pickle.loads(pickle.dumps(err))
        except Exception:
            raise RuntimeError(f"{type(err).__name__}: {err}\n{traceback.format_exc()}") from None
        raise


def _run_pool(fn: Callable[..., Any], units: Sequence[tuple], workers: int
              ) -> Iterator[tuple[int, Any, BaseException | None]]:
    """The process pool. A worker that dies (killed, out of memory, a crash in the simulator)
    breaks the whole pool and fails every unit still in it: those units run again in a new
    pool, each at most :data:`RAY_MAX_RETRIES` times, as Ray retries a lost task."""
    ctx = multiprocessing.get_context("spawn")
    tries = dict.fromkeys(range(len(units)), 0)
    todo = list(range(len(units)))
    while todo:
        n = min(workers, len(todo))
        counter = ctx.Value("i", 0) if _pin_workers(n) else None
        again = []
        with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=worker_init,
                                    initargs=(counter,)) as pool:
            futures = {pool.submit(_pool_unit, fn, *units[i]): i for i in todo}
            try:
                for fut in cf.as_completed(futures):
                    i = futures[fut]
                    try:
                        result = fut.result()
                    except BrokenProcessPool as err:
                        tries[i] += 1
                        if tries[i] <= RAY_MAX_RETRIES:
                            again.append(i)
                        else:
                            yield i, None, err
                        continue
                    except Exception as err:
                        yield i, None, err
                        continue
                    yield i, result, None
            finally:
                # Closed early (Ctrl-C, a failed write in the caller): drop the queued units
                # instead of running them all for results nobody reads; a resume redoes them.
                pool.shutdown(wait=False, cancel_futures=True)
        if again:
            log.warning("a worker process died: %d unit(s) run again in a new pool", len(again))
        todo = sorted(again)


def _ray_unit(fn: Callable[..., Any], unit: tuple) -> Any:
    # Runs in a Ray worker process: Ray sets OMP_NUM_THREADS=1 for one-CPU tasks; cap the rest
    # (numpy's OpenBLAS among them, loaded before the variables were read).
    limit_threads(1)
    return fn(*unit)


def ray_py_modules(modules: Sequence[str]) -> list[str]:
    """What Ray's ``runtime_env["py_modules"]`` ships for ``modules``: the folder of each one's
    top-level package (Ray uploads it under its name), or the file of a single-file module."""
    import importlib

    out: list[str] = []
    for top in sorted({m.split(".")[0] for m in modules}):
        mod = importlib.import_module(top)
        paths = list(getattr(mod, "__path__", []))
        if len(paths) > 1:
            raise ValueError(f"expected {top!r} to live in one folder to ship it to Ray's workers, got {paths}: "
                             "install it on every node instead")
        item = paths[0] if paths else str(mod.__file__)
        if item not in out:
            out.append(item)
    return out


def ray_init_kwargs(workers: int, address: str | None, py_modules: Sequence[str] = ()) -> dict[str, Any]:
    """The ``ray.init`` arguments of this package's jobs: a local cluster of ``workers`` CPUs
    (or the cluster at ``address``), one BLAS thread per worker, this checkout on the workers'
    path and ``py_modules`` shipped with the job."""
    env = {var: "1" for var in THREAD_ENV_VARS}
    # Workers must import this checkout's packages; on a multi-host cluster every node
    # needs the package installed (docs/scale.md).
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    runtime_env: dict[str, Any] = {"env_vars": env}
    if py_modules:  # Ray uploads them to every node for this job only
        runtime_env["py_modules"] = ray_py_modules(py_modules)
    init_kw: dict[str, Any] = dict(runtime_env=runtime_env, log_to_driver=False,
                                   include_dashboard=False, configure_logging=False)
    if address is None:
        init_kw["num_cpus"] = workers
    else:
        init_kw["address"] = address
    return init_kw


def _run_ray(fn: Callable[..., Any], units: Sequence[tuple], workers: int, address: str | None,
             py_modules: Sequence[str] = ()) -> Iterator[tuple[int, Any, BaseException | None]]:
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        ray.init(**ray_init_kwargs(workers, address, py_modules))
    elif py_modules:
        log.warning("Ray was started by the caller: the workers must import %s themselves (ray.init("
                    "runtime_env={'py_modules': ...}), or the package installed on every node)", ", ".join(py_modules))
    try:
        remote = ray.remote(num_cpus=1, max_retries=RAY_MAX_RETRIES)(_ray_unit)
        pending = {remote.remote(fn, unit): i for i, unit in enumerate(units)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    yield i, ray.get(ref), None
                except ray.exceptions.RayTaskError as err:  # fn raised: the cause is inside
                    yield i, None, err.as_instanceof_cause()
                except ray.exceptions.RayError as err:  # retries spent: a lost unit, said so
                    yield i, None, err
    finally:
        if started_here:
            ray.shutdown()
