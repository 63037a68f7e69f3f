"""The exact solver's requests, in worker processes that can be stopped.

A spectrum takes milliseconds for the presets, but the exact solver's time grows
steeply with the lobe exponents (``ob`` 50: about a second; ``ob`` 1000: most of a
minute), and a call into the core cannot be interrupted from another thread. So
each request runs in one of :data:`WORKERS` child processes (spawned once, each
with phyllo imported), and a request that runs past its bound (:data:`SOLVE_SECONDS`
for a spectrum), or whose client goes away, has its worker killed and replaced.
Queued requests wait for a free worker; the answer is the worker's text or its
error. A request names its task (:data:`TASKS`: a spectrum or a fit); a worker whose
peak memory has passed :data:`RETIRE_MIB` (a fit with free lobe exponents keeps
several prepared geometries) is replaced after its answer.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import resource
import signal
import sys
import threading
from collections.abc import Awaitable, Callable, Mapping
from typing import Any

import anyio

from phyllo._errors import bad_input

#: Longest a spectrum request may compute, s.
SOLVE_SECONDS = 60.0
#: Longest a worker may take to start (spawn, import phyllo), s.
BOOT_SECONDS = 120.0
#: Worker processes: one more than the cores, so that a long solve leaves the page's
#: redraws a worker.
WORKERS = (os.cpu_count() or 2) + 1
#: Peak resident memory past which a worker is replaced after its answer, MiB.
RETIRE_MIB = 512
#: What a worker runs, by task name: ``module:function`` of the request body,
#: returning ``(text, media type)``; imported in the worker on first use.
TASKS = {
    "spectrum": "phyllo.serve._spectrum:spectrum_text",
    "invert": "phyllo.serve._invert:invert_text",
}


class SolverTimeout(Exception):
    """The request ran past its bound (:data:`SOLVE_SECONDS` for a spectrum)."""


class ClientGone(Exception):
    """The client disconnected before the answer."""


def _task(name: str) -> Callable[[Mapping[str, Any]], tuple[str, str]]:
    module, _, function = TASKS[name].partition(":")
    return getattr(importlib.import_module(module), function)


def _peak_mib() -> float:
    """This process's peak resident memory, MiB (``ru_maxrss``: KiB on Linux, bytes
    on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1 << 20) if sys.platform == "darwin" else peak / 1024


def _serve_requests(conn: Any) -> None:
    """A worker's loop: ``("ready", None)`` once phyllo is imported, then ``(task,
    body)`` in, ``("ok", (text, media), peak)``, ``("bad", message, peak)`` or
    ``("internal", message, peak)`` out (``peak``: the worker's peak memory, MiB),
    until the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _task("spectrum")

    conn.send(("ready", None))
    while True:
        try:
            task, body = conn.recv()
        except (EOFError, OSError):
            return
        try:
            out: tuple[str, Any] = ("ok", _task(task)(body))
        except (ValueError, TypeError, OverflowError) as e:
            out = ("bad", str(e))
        except Exception as e:  # noqa: BLE001 - the parent answers 500 with it
            out = ("internal", f"{type(e).__name__}: {e}")
        try:
            conn.send((*out, _peak_mib()))
        except (EOFError, OSError):
            return


class _Worker:
    def __init__(self, ctx: Any) -> None:
        parent, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve_requests, args=(child,), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent
        self.ready = False

    async def wait_ready(self) -> bool:
        """Wait for the worker's first message (its start, not counted in the
        bound); ``False`` if it ended instead."""
        if not self.ready:
            with anyio.move_on_after(BOOT_SECONDS):
                await anyio.wait_readable(self.conn.fileno())
                try:
                    self.ready = (await anyio.to_thread.run_sync(self.conn.recv))[
                        0
                    ] == "ready"
                except (EOFError, OSError):
                    return False
        return self.ready

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join(5)
        self.conn.close()


class SolverPool:
    """:data:`WORKERS` worker processes, started on first use."""

    def __init__(self, workers: int = WORKERS) -> None:
        self.size = workers
        self._ctx = multiprocessing.get_context("spawn")
        self._idle: list[_Worker] = []
        self._slots: anyio.Semaphore | None = None
        self._lock = threading.Lock()
        self.replaced = 0

    def start(self) -> None:
        with self._lock:
            if self._slots is None:
                self._idle = [_Worker(self._ctx) for _ in range(self.size)]
                self._slots = anyio.Semaphore(self.size)

    def close(self) -> None:
        with self._lock:
            for w in self._idle:
                w.kill()
            self._idle = []

    def pids(self) -> list[int]:
        return [w.proc.pid for w in self._idle if w.proc.pid is not None]

    async def run(
        self,
        body: Mapping[str, Any],
        disconnected: Callable[[], Awaitable[None]],
        task: str = "spectrum",
        seconds: float | None = None,
    ) -> tuple[str, Any]:
        """``body`` run by ``task`` (:data:`TASKS`) in a worker: ``(kind,
        payload)`` as the worker sends it; :class:`SolverTimeout` past ``seconds``
        (default :data:`SOLVE_SECONDS`), :class:`ClientGone` when ``await
        disconnected()`` returns first (the worker is then replaced)."""
        if task not in TASKS:
            raise bad_input(f"unknown task: {task!r} (allowed: {', '.join(TASKS)})")
        bound = SOLVE_SECONDS if seconds is None else seconds
        self.start()
        assert self._slots is not None
        async with self._slots:
            ready = [i for i, w in enumerate(self._idle) if w.ready]
            worker = self._idle.pop(ready[-1] if ready else -1)
            try:
                outcome = await self._wait(
                    worker, (task, dict(body)), bound, disconnected
                )
            except BaseException:
                self._replace(worker)
                raise
            if outcome[0] in ("timeout", "gone", "dead") or outcome[1][2] > RETIRE_MIB:
                self._replace(worker)
            else:
                self._idle.append(worker)
        if outcome[0] == "timeout":
            raise SolverTimeout
        if outcome[0] == "gone":
            raise ClientGone
        if outcome[0] == "dead":
            return "internal", "the solver's worker process ended"
        return outcome[1][:2]

    def _replace(self, worker: _Worker) -> None:
        worker.kill()
        self._idle.append(_Worker(self._ctx))
        self.replaced += 1

    @staticmethod
    async def _wait(
        worker: _Worker,
        request: tuple[str, dict[str, Any]],
        seconds: float,
        disconnected: Callable[[], Awaitable[None]],
    ) -> tuple[str, Any]:
        outcome: list[tuple[str, Any]] = []
        if not await worker.wait_ready():
            return ("dead", None)
        try:
            worker.conn.send(request)
        except (OSError, ValueError):
            return ("dead", None)
        async with anyio.create_task_group() as tg:

            async def answer() -> None:
                with anyio.move_on_after(seconds):
                    await anyio.wait_readable(worker.conn.fileno())
                    try:
                        got = await anyio.to_thread.run_sync(worker.conn.recv)
                        outcome.append(("done", got))
                    except (EOFError, OSError):
                        outcome.append(("dead", None))
                if not outcome:
                    outcome.append(("timeout", None))
                tg.cancel_scope.cancel()

            async def gone() -> None:
                await disconnected()
                if not outcome:
                    outcome.append(("gone", None))
                tg.cancel_scope.cancel()

            tg.start_soon(answer)
            tg.start_soon(gone)
        return outcome[0]
