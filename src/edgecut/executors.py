"""Where a campaign's trials run: this process, a local ``loky`` pool, or a Dask cluster.

:func:`open_executor` checks the choice and, for Dask, connects at once, so that a wrong
address fails before anything is run or stored. :meth:`Executor.run` yields
``fn(spec, index)`` (or ``fn(spec, index, extra[index])``) for every index as each
finishes, in any order; only ``spec``, the index and its extra travel to a worker. The
executors know nothing of trials or stores.

Faults: a trial's own exception comes back as it was raised. Anything else that stops the
executor (the Dask scheduler gone, every worker that ran a task dead, a local worker
process killed) raises one :class:`ExecutorError` whose one-line message names the
executor; the campaign adds what was stored. A killed Dask worker is no fault: the
scheduler reruns its tasks elsewhere (a task may then run twice, which a trial, a pure
function of ``spec`` and its index, allows).

This module imports ``joblib`` and ``distributed`` only when they are used.
"""

from __future__ import annotations

import contextlib
import socket
import uuid
from collections.abc import Callable, Generator, Mapping, Sequence
from types import TracebackType
from typing import Any, TypeVar

from edgecut._workers import wait_for_workers
from edgecut.exceptions import EdgecutError, InvalidValueError

__all__ = ["Executor", "ExecutorError", "open_executor", "probe_scheduler"]

R = TypeVar("R")


class ExecutorError(EdgecutError, RuntimeError):
    """The executor cannot run (more) tasks: its scheduler or workers are gone; one line."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class Executor:
    """Runs ``fn(spec, index)`` for many indices; a context manager closing what it opened.

    Attributes:
        where: What runs the tasks, for messages ("this process", "the Dask scheduler
            'tcp://...'").
    """

    where = "this process"

    def run(
        self,
        fn: Callable[..., R],
        spec: Any,
        todo: Sequence[int],
        extra: Mapping[int, Any] | None = None,
    ) -> Generator[R, None, None]:
        """Yield ``fn(spec, i)`` for every ``i`` of ``todo`` as each finishes.

        Args:
            fn: A module-level function (it travels to the workers by reference).
            spec: Its first argument, the same for every task.
            todo: The indices, one task each.
            extra: Per index, a third argument (``fn(spec, i, extra[i])``): what one task
                needs that the others do not (a fruit session's memory); ``None`` for none.

        Raises:
            ExecutorError: If the executor stops before every task has finished.
        """
        for index in todo:
            yield fn(spec, index, *_extra(extra, index))

    def close(self) -> None:
        """Release what :func:`open_executor` opened (a Dask client it connected)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _extra(extra: Mapping[int, Any] | None, index: int) -> tuple[Any, ...]:
    return () if extra is None else (extra[index],)


class _LocalPool(Executor):
    """joblib's reusable ``loky`` pool of ``workers`` processes."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.where = f"the pool of {workers} local worker processes"

    def run(
        self,
        fn: Callable[..., R],
        spec: Any,
        todo: Sequence[int],
        extra: Mapping[int, Any] | None = None,
    ) -> Generator[R, None, None]:
        if len(todo) <= 1:
            yield from super().run(fn, spec, todo, extra)
            return
        from joblib import Parallel, delayed
        from joblib.externals.loky.process_executor import TerminatedWorkerError

        wait_for_workers()
        parallel = Parallel(
            n_jobs=min(self.workers, len(todo)),
            backend="loky",
            return_as="generator_unordered",
            batch_size=1,
        )
        try:
            yield from parallel(delayed(fn)(spec, i, *_extra(extra, i)) for i in todo)
        except TerminatedWorkerError:
            raise ExecutorError(
                f"a process of {self.where} died (killed, or out of memory) while running a task"
            ) from None


class _DaskCluster(Executor):
    """A ``distributed.Client``: given by the caller, or connected (and closed) here."""

    def __init__(self, client: Any, address: str, own: bool) -> None:
        self.client = client
        self.address = address
        self.own = own
        self.where = f"the Dask scheduler {address!r}"

    def close(self) -> None:
        if self.own:
            with contextlib.suppress(Exception):  # a client whose scheduler is gone
                self.client.close()

    def run(
        self,
        fn: Callable[..., R],
        spec: Any,
        todo: Sequence[int],
        extra: Mapping[int, Any] | None = None,
    ) -> Generator[R, None, None]:
        if not todo:
            return
        from distributed import as_completed

        client = self.client
        futures: list[Any] = []
        try:
            try:
                spec_future = client.scatter(spec, broadcast=True, hash=False)
                run = uuid.uuid4().hex[:8]
                futures = [
                    client.submit(
                        fn,
                        spec_future,
                        i,
                        *_extra(extra, i),
                        pure=False,
                        key=f"edgecut-trial-{i}-{run}",
                    )
                    for i in todo
                ]
                finished = as_completed(futures)
            except Exception as exc:
                raise self._lost(exc) from None
            for future in finished:
                yield self._result(future)
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                with contextlib.suppress(Exception):
                    client.cancel(pending)

    def _result(self, future: Any) -> Any:
        try:
            return future.result()
        except Exception as exc:
            if future.status == "error" and type(exc).__name__ != "KilledWorker":
                raise  # the task's own exception, as the local executors raise it
            raise self._lost(exc) from None

    def _lost(self, exc: Exception) -> ExecutorError:
        name = type(exc).__name__
        if name == "KilledWorker":
            task = exc.args[0] if exc.args else "?"
            return ExecutorError(
                f"every Dask worker that ran task {task!r} died while running it; "
                f"{self.where} gave up on it"
            )
        if getattr(exc, "reason", None) == "scheduler-connection-lost":
            return ExecutorError(f"lost the connection to {self.where}")
        return ExecutorError(f"lost {self.where}: {_one_line(exc)}")


def open_executor(workers: int, scheduler: Any = None) -> Executor:
    """The executor of ``workers`` local processes, or of a Dask cluster; connected now.

    Args:
        workers: Local worker processes; 1 runs the tasks in this process.
        scheduler: ``None``, a Dask scheduler address (``"tcp://host:8786"``) or a
            ``distributed.Client``; overrides ``workers``.

    Returns:
        The executor; use it as a context manager (it closes a client it connected).

    Raises:
        InvalidValueError: If ``scheduler`` is of another type or not an address.
        ExecutorError: If ``distributed`` is not installed, the scheduler cannot be
            reached (a TCP address nobody listens on fails at once, not after
            distributed's connect timeout), or the client given is closed.
    """
    if scheduler is None:
        return Executor() if workers == 1 else _LocalPool(workers)
    try:
        from distributed import Client
    except ImportError:
        raise ExecutorError(
            "scheduler= needs Dask's distributed package: pip install dask distributed"
        ) from None
    if isinstance(scheduler, str):
        probe_scheduler(scheduler)
        try:
            client = Client(scheduler)
        except Exception as exc:  # OSError, TimeoutError: distributed's connect timeout
            raise ExecutorError(
                f"cannot connect to the Dask scheduler {scheduler!r}: {_one_line(exc)}"
            ) from None
        return _DaskCluster(client, scheduler, own=True)
    if isinstance(scheduler, Client):
        address = str(getattr(scheduler.scheduler, "address", None) or "?")
        if scheduler.status != "running":
            raise ExecutorError(
                f"the distributed.Client of the Dask scheduler {address!r} is "
                f"{scheduler.status}, not running"
            )
        return _DaskCluster(scheduler, address, own=False)
    raise InvalidValueError(
        "scheduler must be a Dask scheduler address ('tcp://host:8786') or a "
        f"distributed.Client; got {type(scheduler).__name__}"
    )


def probe_scheduler(address: str) -> None:
    """Refuse at once a TCP scheduler address that nothing listens on.

    distributed's ``Client`` retries a refused connection until its connect timeout
    (``distributed.comm.timeouts.connect``, 30 s by default); one plain TCP connection
    tells a refusal in milliseconds. Other protocols are left to the client.
    """
    from dask.config import get as config_get
    from dask.utils import parse_timedelta
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, location = parse_address(address, strict=False)
        if scheme not in ("tcp", "tls"):
            return
        host, port = parse_host_port(location, 8786)
    except (ValueError, TypeError) as exc:
        raise InvalidValueError(
            f"scheduler {address!r} is not a Dask scheduler address (tcp://host:port): {exc}"
        ) from None
    timeout = parse_timedelta(config_get("distributed.comm.timeouts.connect"), "s")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        why = exc.strerror or _one_line(exc)
        raise ExecutorError(f"cannot connect to the Dask scheduler {address!r}: {why}") from None
