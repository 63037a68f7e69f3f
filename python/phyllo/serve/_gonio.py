"""``POST /api/gonio``: the goniophotometer's BRDF and BTDF in the plane of
incidence (the paper's Figure 7) at one wavelength, from a Monte Carlo run in the
background, streamed as it goes.

The run is bounded: at most :data:`MAX_RAYS` rays and :data:`MAX_SECONDS` seconds,
at most :data:`MAX_RUNNING` runs at once (more wait, up to :data:`MAX_WAITING`; then
HTTP 429). It is shot in chunks of a quarter of a second or so (independent
streams: chunk ``k`` has seed ``k``), combined by their rays, and one JSON line of
the estimate so far goes out after each chunk. The run stops between chunks when
the client goes away (the page closes the request when its inputs change), within
one chunk.

Request keys: the leaf (``"preset"`` or ``"leaf"``), ``"side"`` (``"adaxial"``,
default, or ``"abaxial"``), ``"wavelength"`` (nm, default 550), ``"incidence"``
(degrees, default 30), ``"source"`` (default ``"collimated"``), ``"rays"`` (default
:data:`DEFAULT_RAYS`). The answer is ``application/x-ndjson``: lines ``{"type":
"queued"}``, then ``{"type": "progress", ...}`` per chunk and one ``{"type": "done",
...}`` with ``rays``, ``rays_requested``, ``elapsed_s``, ``stopped`` (``null``, or
why the run stopped short) and ``result``: ``side``, ``wavelength_nm``,
``incidence_deg``, ``source``, ``angle_deg`` (polar band centres, negative toward
the source), ``brdf``, ``brdf_se``, ``btdf``, ``btdf_se`` (1/sr) and the
directional-hemispherical ``reflectance``, ``transmittance`` and their ``*_se``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import threading
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import anyio
import numpy as np

import phyllo
from phyllo._errors import bad_input
from phyllo.serve._leaf import echo, leaf_from_request
from phyllo.serve._spectrum import check_keys

KEYS = ("leaf", "preset", "side", "wavelength", "incidence", "source", "rays")
DEFAULT_RAYS = 1_000_000
MAX_RAYS = 10_000_000
MAX_SECONDS = 60.0
MAX_RUNNING = 2
MAX_WAITING = 8
#: Wall time a chunk aims at, s, and the bounds of its rays.
CHUNK_SECONDS = 0.25
CHUNK_RAYS = (10_000, 1_000_000)
#: The first chunk's rays, before the rate is known.
FIRST_CHUNK_RAYS = 50_000


def _number(body: Mapping[str, Any], key: str, default: float) -> float:
    v = body.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TypeError(f"invalid {key}: {echo(v)} (allowed: a number)")
    return float(v)


@dataclass
class Job:
    """One run: its validated inputs, its progress and how it ended."""

    id: int
    leaf: phyllo.Leaf
    side: str
    wavelength_nm: float
    incidence_deg: float
    source: str
    rays_requested: int
    rays: int = 0
    status: str = "waiting"
    started: float = field(default_factory=time.monotonic)
    elapsed_s: float = 0.0
    cancel: threading.Event = field(default_factory=threading.Event)

    def summary(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "status": self.status,
            "rays": self.rays,
            "rays_requested": self.rays_requested,
            "elapsed_s": round(self.elapsed_s, 3),
        }


class _Sum:
    """The plane-of-incidence estimates of the chunks so far, weighted by rays:
    ``f = sum(n_k f_k) / N`` with ``se = sqrt(sum(n_k^2 se_k^2)) / N``."""

    def __init__(self) -> None:
        self.n = 0
        self.angle: list[float] = []
        self.f: dict[str, Any] = {}
        self.var: dict[str, Any] = {}

    def add(self, bdf: phyllo.BDF, n: int) -> None:
        parts = {}
        for which in ("brdf", "btdf"):
            angle, value, se = bdf.plane_of_incidence(which)
            parts[which] = (value[0], se[0])
        parts["reflectance"] = (bdf.reflectance[0], bdf.reflectance_se[0])
        parts["transmittance"] = (bdf.transmittance[0], bdf.transmittance_se[0])
        self.angle = [float(a) for a in angle]
        for k, (value, se) in parts.items():
            self.f[k] = self.f.get(k, 0.0) + n * np.asarray(value)
            self.var[k] = self.var.get(k, 0.0) + (n * np.asarray(se)) ** 2
        self.n += n

    def result(self) -> dict[str, Any]:
        out: dict[str, Any] = {"angle_deg": self.angle}
        for k in self.f:
            value = self.f[k] / self.n
            se = np.sqrt(self.var[k]) / self.n
            out[k] = value.tolist() if np.ndim(value) else float(value)
            out[f"{k}_se"] = se.tolist() if np.ndim(se) else float(se)
        return out


class GonioRuns:
    """The server's goniophotometer runs: validation, the bounds, the streaming."""

    def __init__(self, threads: int | None = None) -> None:
        self.threads = threads or max(1, (os.cpu_count() or 2) - 1)
        self._ids = itertools.count(1)
        self._running: dict[int, Job] = {}
        self._recent: deque[Job] = deque(maxlen=20)
        self._waiting = 0
        self._slots: anyio.Semaphore | None = None

    def limits(self) -> dict[str, Any]:
        return {
            "default_rays": DEFAULT_RAYS,
            "max_rays": MAX_RAYS,
            "max_seconds": MAX_SECONDS,
            "max_running": MAX_RUNNING,
            "max_waiting": MAX_WAITING,
        }

    def status(self) -> dict[str, Any]:
        """The limits, the runs in progress and the last 20 that ended."""
        return {
            "limits": self.limits(),
            "running": [j.summary() for j in self._running.values()],
            "waiting": self._waiting,
            "recent": [j.summary() for j in reversed(self._recent)],
        }

    def _measure(self, job: Job, rays: int, seed: int) -> phyllo.BDF:
        return phyllo.goniophotometer(
            job.leaf,
            side=job.side,
            wavelength_nm=job.wavelength_nm,
            incidence_deg=job.incidence_deg,
            rays=rays,
            seed=seed,
            threads=self.threads,
            source=job.source,
        )

    def prepare(self, body: Mapping[str, Any]) -> Job:
        """A validated job (``ValueError`` for a bad value, as the core says it; the
        core checks the leaf, wavelength, angle and source by a one-ray run)."""
        check_keys(body, KEYS)
        side = body.get("side", "adaxial")
        if side not in ("adaxial", "abaxial"):
            raise bad_input(f"invalid side: {echo(side)} (allowed: adaxial or abaxial)")
        rays = body.get("rays", DEFAULT_RAYS)
        if (
            isinstance(rays, bool)
            or not isinstance(rays, int)
            or not (1 <= rays <= MAX_RAYS)
        ):
            raise bad_input(
                f"invalid rays: {echo(rays)} (allowed: an integer from 1 to "
                f"{MAX_RAYS} in phyllo serve)"
            )
        source = body.get("source", "collimated")
        if not isinstance(source, str):
            raise TypeError(
                f"invalid source: {echo(source)} (allowed: disk or collimated)"
            )
        job = Job(
            id=next(self._ids),
            leaf=leaf_from_request(body),
            side=side,
            wavelength_nm=_number(body, "wavelength", 550.0),
            incidence_deg=_number(body, "incidence", 30.0),
            source=source,
            rays_requested=rays,
        )
        self._measure(job, 1, 0)
        return job

    def cancel_all(self) -> None:
        """Stop every run at its next chunk (the server is shutting down)."""
        for job in list(self._running.values()):
            job.cancel.set()

    def too_busy(self) -> bool:
        return self._waiting >= MAX_WAITING

    async def run(self, job: Job, line: Any) -> None:
        """Run ``job``, calling ``await line(obj)`` with each line's object; a
        cancellation (the client gone) ends it between chunks."""
        if self._slots is None:
            self._slots = anyio.Semaphore(MAX_RUNNING)
        await line({"type": "queued", "job": job.id})
        self._waiting += 1
        try:
            await self._slots.acquire()
        finally:
            self._waiting -= 1
        try:
            await self._run(job, line)
        finally:
            self._slots.release()
            self._running.pop(job.id, None)
            if job.status in ("waiting", "running"):
                job.status = "cancelled"
            self._recent.append(job)

    async def _run(self, job: Job, line: Any) -> None:
        job.status = "running"
        self._running[job.id] = job
        start = time.monotonic()
        total = _Sum()
        chunk = min(FIRST_CHUNK_RAYS, job.rays_requested)
        stopped = None
        for seed in itertools.count():
            if job.cancel.is_set():
                return
            n = min(chunk, job.rays_requested - job.rays)
            t0 = time.monotonic()
            bdf = await anyio.to_thread.run_sync(partial(self._measure, job, n, seed))
            dt = max(time.monotonic() - t0, 1e-6)
            total.add(bdf, n)
            job.rays += n
            job.elapsed_s = time.monotonic() - start
            if job.rays >= job.rays_requested:
                break
            if job.elapsed_s + dt > MAX_SECONDS:
                stopped = f"time limit ({MAX_SECONDS:g} s) after {job.rays} rays"
                break
            await line(self._line("progress", job, total, None))
            lo, hi = CHUNK_RAYS
            chunk = int(min(hi, max(lo, n / dt * CHUNK_SECONDS)))
        job.status = "done" if stopped is None else "stopped"
        await line(self._line("done", job, total, stopped))

    @staticmethod
    def _line(kind: str, job: Job, total: _Sum, stopped: str | None) -> dict:
        return {
            "type": kind,
            "job": job.id,
            "rays": job.rays,
            "rays_requested": job.rays_requested,
            "elapsed_s": round(job.elapsed_s, 3),
            "stopped": stopped,
            "result": {
                "side": job.side,
                "wavelength_nm": job.wavelength_nm,
                "incidence_deg": job.incidence_deg,
                "source": job.source,
                **total.result(),
            },
        }


class GonioStream:
    """The ASGI answer of one run: NDJSON lines while it runs, and a listener that
    cancels it when the client disconnects."""

    def __init__(self, runs: GonioRuns, job: Job) -> None:
        self.runs = runs
        self.job = job

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        await send(
            {
                "type": "http.response.start",
                "status": 200,
                "headers": [
                    (b"content-type", b"application/x-ndjson"),
                    (b"cache-control", b"no-store"),
                ],
            }
        )

        async def line(obj: dict) -> None:
            text = json.dumps(obj, allow_nan=False, default=_finite) + "\n"
            await send(
                {"type": "http.response.body", "body": text.encode(), "more_body": True}
            )

        gone = False
        async with anyio.create_task_group() as tg:

            async def listen() -> None:
                nonlocal gone
                while (await receive())["type"] != "http.disconnect":
                    pass
                gone = True
                self.job.cancel.set()
                tg.cancel_scope.cancel()

            tg.start_soon(listen)
            await self.runs.run(self.job, line)
            tg.cancel_scope.cancel()
        if not gone:
            await send({"type": "http.response.body", "body": b"", "more_body": False})


def _finite(x: Any) -> Any:
    if isinstance(x, (np.floating, np.integer)):
        v = float(x)
        return v if math.isfinite(v) else None
    raise TypeError(f"not JSON: {type(x).__name__}")
