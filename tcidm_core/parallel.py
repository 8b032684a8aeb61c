"""Run one function over many items as Ray tasks (or in-process), results in input order.

`map_tasks(fn, items)` starts a local Ray in this process (loopback only, logs in a temporary
folder, shut down afterwards), or joins a running cluster with `address`. Each task's exception is
caught where it ran and comes back as a `TaskError`, so one failed item never stops the others.
`serial=True` runs the same wrapper in this process: results are identical to a Ray run as long as
`fn` is deterministic. `fn` must be a picklable top-level function and its items picklable.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import shutil
import socket
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from tqdm import tqdm

from tcidm_core.errors import ClusterError, MissingDependencyError, TaskFailedError, TcidmError

T = TypeVar("T")
R = TypeVar("R")

RAY_INSTALL = 'pip install -e ".[ray]"'
# Read by Ray at import: "0" keeps a local Ray's node address at 127.0.0.1 (see `_import_ray`).
LOCAL_ONLY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
# Variables the tasks read (offscreen GL for rendering, plugin strictness) that must reach workers.
FORWARDED_ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "EGL_DEVICE_ID", "TCIDM_STRICT_PLUGINS")


@dataclass(frozen=True)
class TaskError:
    """What one task raised: the exception's type name, message and formatted traceback.

    `bad_input` is True for a `TcidmError` (the input was wrong), False for anything else (a bug
    or a crashed worker).
    """

    type: str
    message: str
    traceback: str
    bad_input: bool

    def one_line(self) -> str:
        first = self.message.strip().splitlines()[0] if self.message.strip() else ""
        return f"{self.type}: {first}" if first else self.type


@dataclass(frozen=True)
class TaskResult(Generic[R]):
    """Outcome of one item: `value` when it succeeded, else `error`; `seconds` of wall time."""

    label: str
    value: R | None
    error: TaskError | None
    seconds: float

    @property
    def ok(self) -> bool:
        return self.error is None

    def unwrap(self) -> R:
        """The value, or `TaskFailedError` naming the item and what it raised."""
        if self.error is not None:
            raise TaskFailedError(f"task {self.label}: {self.error.one_line()}")
        return self.value  # type: ignore[return-value]


def run_task(fn: Callable[[T], R], item: T, label: str) -> TaskResult[R]:
    """Call `fn(item)` and catch what it raises (this is what each Ray task executes)."""
    start = time.perf_counter()
    try:
        value = fn(item)
    except Exception as exc:
        error = TaskError(
            type=type(exc).__name__,
            message=str(exc),
            traceback=traceback.format_exc(),
            bad_input=isinstance(exc, TcidmError),
        )
        return TaskResult(label, None, error, time.perf_counter() - start)
    return TaskResult(label, value, None, time.perf_counter() - start)


def map_tasks(
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    labels: Sequence[str] | None = None,
    workers: int | None = None,
    address: str | None = None,
    progress: str | None = "tasks",
    serial: bool = False,
    env_vars: Mapping[str, str] | None = None,
) -> list[TaskResult[R]]:
    """`fn` over `items`, one Ray task each; the results in the order of `items`.

    workers: tasks in flight at once (None: every CPU of the cluster); on a local Ray this is
        also its CPU count. address: a running cluster ("auto", "HOST:PORT", "ray://..."); None
        starts a local Ray (or reuses the one already initialised in this process).
    progress: the progress bar's label (None: no bar). serial: run in this process, no Ray.
    env_vars: extra environment variables for the workers, besides `FORWARDED_ENV`.
    labels: one name per item for errors and the bar (default: `str(item)`).
    """
    items = list(items)
    names = [str(item) for item in items] if labels is None else [str(x) for x in labels]
    if len(names) != len(items):
        raise TcidmError(f"map_tasks: {len(names)} labels for {len(items)} items; need one each")
    if workers is not None and workers < 1:
        raise TcidmError(f"workers={workers}: expected an integer >= 1 (or None: all CPUs)")
    with tqdm(
        total=len(items), desc=progress, unit="task", disable=progress is None or None
    ) as bar:
        if serial:
            results = []
            for item, name in zip(items, names):
                results.append(run_task(fn, item, name))
                bar.update()
            return results
        with ray_session(workers, address, env_vars) as ray:
            return _run_on_ray(ray, fn, items, names, workers, bar)


def ray_available() -> bool:
    """Whether Ray is installed (without importing it)."""
    try:
        return importlib.util.find_spec("ray") is not None
    except ValueError:  # `ray` in sys.modules without a spec (e.g. set to None)
        return False


def _import_ray(local: bool) -> Any:
    """`import ray`; on its first import for a local Ray, with its node address kept at 127.0.0.1.

    Ray reads `LOCAL_ONLY_ENV` once, at import: set to 0, a local Ray's processes talk over the
    loopback address instead of the host's own address.
    """
    saved = os.environ.get(LOCAL_ONLY_ENV)
    if local and "ray" not in sys.modules:
        os.environ.setdefault(LOCAL_ONLY_ENV, "0")
    try:
        import ray
    except ImportError:
        raise MissingDependencyError(
            f"parallel runs need Ray, which is not installed: {RAY_INSTALL} "
            "(or run serially: --serial / serial=True)"
        ) from None
    finally:
        if saved is None:
            os.environ.pop(LOCAL_ONLY_ENV, None)
    return ray


def _worker_env(extra: Mapping[str, str] | None) -> dict[str, str]:
    env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
    env.update(extra or {})
    return env


@contextmanager
def ray_session(
    workers: int | None = None,
    address: str | None = None,
    env_vars: Mapping[str, str] | None = None,
) -> Iterator[Any]:
    """The `ray` module, initialised, for one or more `map_tasks` calls.

    Reuses a Ray this process has already initialised (and leaves it running). Otherwise starts a
    local one (`address` None: `workers` CPUs, default all; bound to 127.0.0.1, no dashboard, no
    usage reporting, logs in a temporary folder) or joins the cluster at `address`; either is
    shut down on exit and the local one's logs removed. `FORWARDED_ENV` and `env_vars` reach the
    workers: a local Ray inherits them (and this process's `sys.path`, so that functions of scripts
    and test modules can be imported) from this process, a cluster gets them as the job's runtime
    environment.
    """
    local = address is None
    ray = _import_ray(local)
    if address is not None:
        _check_reachable(address)
    if ray.is_initialized():
        yield ray
        return
    env = _worker_env(env_vars)
    quiet: dict[str, Any] = {"logging_level": logging.ERROR, "log_to_driver": False}
    temp_dir = None
    if local:
        temp_dir = tempfile.mkdtemp(prefix="tcidm-ray-")
        saved = dict(os.environ)
        # Workers import `fn` by module name: give them this process's import path.
        path = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
        os.environ.update({"RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": path, **env})
        try:
            ray.init(
                num_cpus=workers or os.cpu_count() or 1,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                _temp_dir=temp_dir,
                **quiet,
            )
        except BaseException:
            shutil.rmtree(temp_dir, ignore_errors=True)
            raise
        finally:
            os.environ.clear()
            os.environ.update(saved)
    else:
        try:
            ray.init(address=address, runtime_env={"env_vars": env} if env else None, **quiet)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ClusterError(
                f"--address {address}: could not join the Ray cluster: {exc}"
            ) from None
    try:
        yield ray
    finally:
        ray.shutdown()
        if temp_dir is not None:
            shutil.rmtree(temp_dir, ignore_errors=True)


def _check_reachable(address: str) -> None:
    """For HOST:PORT, fail at once if nothing listens there (Ray itself retries for minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "://" in address:
        return  # "auto", "ray://...": Ray resolves them
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as exc:
        raise ClusterError(
            f"--address {address}: nothing accepts connections there ({exc.strerror or exc}); "
            "start a cluster head with `ray start --head`, or leave --address out for a local Ray"
        ) from None


def _run_on_ray(
    ray: Any,
    fn: Callable[[T], R],
    items: list[T],
    names: list[str],
    workers: int | None,
    bar: tqdm,
) -> list[TaskResult[R]]:
    """Submit at most `workers` tasks at a time; collect them as they finish."""
    remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
    fn_ref = ray.put(fn)
    limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    results: list[TaskResult[R] | None] = [None] * len(items)
    pending: dict[Any, int] = {}
    queue = iter(range(len(items)))
    start = {}
    while True:
        for k in queue:
            ref = remote.remote(fn_ref, items[k], names[k])
            pending[ref] = k
            start[k] = time.perf_counter()
            if len(pending) >= limit:
                break
        if not pending:
            break
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            k = pending.pop(ref)
            try:
                results[k] = ray.get(ref)
            except Exception as exc:  # the worker died, or could not load `fn` or the item
                cause = getattr(exc, "cause", None) or exc
                error = TaskError(type(cause).__name__, str(cause), str(exc), bad_input=False)
                results[k] = TaskResult(names[k], None, error, time.perf_counter() - start[k])
            bar.update()
    return [r for r in results if r is not None]
