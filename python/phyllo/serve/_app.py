"""The explorer's ASGI application: the JSON API over the core and the page.

| route | answer |
|---|---|
| ``GET /api/info`` | everything the page starts from: version, models (their parameter tables), presets, measured spectra, instrument ranges, limits |
| ``GET /api/models`` | each model: ``parameters`` (``phyllo._phyllo.parameters``, as is), ``choices``, ``flags``, ``wavelength_range_nm``, ``default_wavelengths`` |
| ``GET /api/parameters/{model}`` | the model's parameter table |
| ``GET /api/presets`` | each preset with its ``leaf`` |
| ``GET /api/measured``, ``GET /api/measured/{id}`` | the shipped measured spectra; one with its data |
| ``POST /api/spectrum`` | ``phyllo spectrum --format json`` (or csv) of the request (:mod:`._spectrum`) |
| ``GET /api/invert`` | each model's fit parameters (``phyllo.invert.parameters``) and default free set, the fit's bounds |
| ``POST /api/invert`` | a leaf fitted to a shipped or uploaded measured spectrum: ``phyllo invert --format json`` of the request, each free parameter with its standard deviation (:mod:`._invert`) |
| ``POST /api/leaf`` | ``{"text", "filename", "model"}`` of an uploaded leaf file -> ``{"leaf"}`` |
| ``POST /api/leaf/toml`` | the request's leaf as a leaf file (TOML) |
| ``GET /api/gonio``, ``POST /api/gonio`` | the runs and limits; a run, streamed (:mod:`._gonio`) |
| ``GET /api/status`` | the solver's workers (:mod:`._solver`) and the runs |
| ``GET /``, ``GET /FILE`` | the page (:mod:`._static`) |

Bad input is HTTP 400 ``{"error": "<the core's one-line message>"}``; an unknown
route 404, a body too large 413, too many waiting runs or fits 429, a fit where
scipy is missing 501, all with ``error``.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Awaitable, Callable
from functools import partial
from pathlib import Path
from typing import Any

import anyio
from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

import phyllo
from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo.serve import _invert, _solver
from phyllo.serve._gonio import GonioRuns, GonioStream
from phyllo.serve._guard import LOOPBACK_NAMES, MAX_BODY_BYTES, BodyTooLarge, Guard
from phyllo.serve._leaf import (
    display_name,
    echo,
    leaf_from_request,
    leaf_from_upload,
    leaf_toml,
    models,
    presets,
)
from phyllo.serve._measured import measured, measured_list
from phyllo.serve._solver import ClientGone, SolverPool, SolverTimeout
from phyllo.serve._spectrum import MAX_WAVELENGTHS, check_keys
from phyllo.serve._static import STATIC_DIR, static_endpoint

#: The instrument's ranges the page's controls use (the core checks them; the tests
#: check the core agrees): incidence in [0, 90) degrees.
INSTRUMENT = {
    "incidence_deg": {
        "meaning": "nominal angle of incidence from the normal",
        "unit": "deg",
        "min": 0.0,
        "min_inclusive": True,
        "max": 90.0,
        "max_inclusive": False,
        "default": 8.0,
    },
    "sources": ["disk", "collimated"],
    "default_source": "disk",
}

Handler = Callable[[Request], Awaitable[Response]]


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": " ".join(str(message).split())}, status_code=status)


def _answer(kind: str, payload: Any, timing: str, t0: float) -> Response:
    """A solver worker's answer: its text (a CSV as a download) with the time since
    ``t0`` as ``server-timing`` ``timing``, or its one-line error (400 for bad input,
    500 for a fault)."""
    if kind == "bad":
        return _error(400, payload)
    if kind == "internal":
        return _error(500, payload)
    text, media = payload
    headers = {"server-timing": f"{timing};dur={(time.perf_counter() - t0) * 1e3:.1f}"}
    if media.startswith("text/csv"):
        headers["content-disposition"] = 'attachment; filename="spectrum.csv"'
    return Response(text, media_type=media, headers=headers)


async def _body(request: Request) -> dict[str, Any]:
    raw = await request.body()
    try:
        body = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as e:
        raise bad_input(f"invalid request body: not JSON ({e})") from None
    if not isinstance(body, dict):
        raise TypeError(f"invalid request body: {echo(body)} (allowed: a JSON object)")
    return body


def _api(handler: Handler) -> Handler:
    """``handler`` with the API's errors: ``ValueError`` and ``TypeError`` (the
    core's messages, bad input) 400, a body too large 413, a ``RuntimeError`` (the
    core's internal error) 500."""

    async def endpoint(request: Request) -> Response:
        try:
            return await handler(request)
        except (ValueError, TypeError, OverflowError) as e:
            return _error(400, str(e))
        except BodyTooLarge:
            return _error(
                413,
                f"invalid request body: more bytes (allowed: at most {MAX_BODY_BYTES} bytes)",
            )
        except RuntimeError as e:
            return _error(500, str(e))

    return endpoint


class Explorer:
    """The routes and their state: the exact solver's worker processes, the
    goniophotometer runs, and a bound on the threads of the other work done here
    (leaf uploads, a run's first check), and the count of fits running."""

    def __init__(self, gonio_threads: int | None = None) -> None:
        self.runs = GonioRuns(gonio_threads)
        self.solver = SolverPool()
        self.limiter = anyio.CapacityLimiter(max(2, os.cpu_count() or 2))
        self.fits = 0

    async def _compute(self, fn: Callable[..., Any], *args: Any) -> Any:
        return await anyio.to_thread.run_sync(fn, *args, limiter=self.limiter)

    async def info(self, request: Request) -> Response:
        data = {
            "version": phyllo.__version__,
            "models": models(),
            "presets": presets(),
            "measured": measured_list(),
            "invert": _invert.fit_parameters(),
            "instrument": INSTRUMENT,
            "limits": {
                "body_bytes": MAX_BODY_BYTES,
                "wavelengths": MAX_WAVELENGTHS,
                "gonio": self.runs.limits(),
            },
        }
        return JSONResponse(data)

    async def models(self, request: Request) -> Response:
        return JSONResponse(models())

    async def parameters(self, request: Request) -> Response:
        return JSONResponse(_phyllo.parameters(request.path_params["model"]))

    async def presets(self, request: Request) -> Response:
        return JSONResponse(presets())

    async def measured_list(self, request: Request) -> Response:
        return JSONResponse(measured_list())

    async def measured(self, request: Request) -> Response:
        return JSONResponse(measured(request.path_params["id"]))

    async def spectrum(self, request: Request) -> Response:
        body = await _body(request)
        t0 = time.perf_counter()
        try:
            kind, payload = await self.solver.run(body, partial(_disconnected, request))
        except SolverTimeout:
            return _error(
                400,
                f"spectrum: the exact solver ran past {_solver.SOLVE_SECONDS:g} s, the bound of "
                "phyllo serve (large lobe exponents such as ob = 1000 make it slow; "
                "phyllo spectrum has no bound)",
            )
        except ClientGone:
            return _error(400, "spectrum: the client went away")
        return _answer(kind, payload, "solve", t0)

    async def invert_info(self, request: Request) -> Response:
        return JSONResponse(_invert.fit_parameters())

    async def invert(self, request: Request) -> Response:
        body = await _body(request)
        why = _invert.unavailable()
        if why is not None:
            return _error(501, why)
        if self.fits >= _invert.MAX_FITS:
            return _error(
                429,
                f"too many fits running (allowed: {_invert.MAX_FITS} at once): try "
                "again when one has ended",
            )
        self.fits += 1
        t0 = time.perf_counter()
        bound = _invert.FIT_SECONDS
        try:
            kind, payload = await self.solver.run(
                body, partial(_disconnected, request), "invert", bound
            )
        except SolverTimeout:
            return _error(
                400,
                f"invert: the fit ran past {bound:g} s, the bound of phyllo serve "
                "(free lobe exponents, ABM-U and many wavelengths make it slow; "
                "phyllo invert has no bound)",
            )
        except ClientGone:
            return _error(400, "invert: the client went away")
        finally:
            self.fits -= 1
        return _answer(kind, payload, "fit", t0)

    async def leaf_upload(self, request: Request) -> Response:
        body = await _body(request)
        check_keys(body, ("text", "filename", "model"))
        leaf = await self._compute(
            leaf_from_upload, body.get("text"), body.get("filename"), body.get("model")
        )
        return JSONResponse(
            {"leaf": leaf.to_dict(), "filename": display_name(body.get("filename"))}
        )

    async def leaf_file(self, request: Request) -> Response:
        body = await _body(request)
        check_keys(body, ("leaf", "preset"))
        leaf = leaf_from_request(body)
        note = f"preset {body['preset']}" if "preset" in body else None
        return Response(
            leaf_toml(leaf, note),
            media_type="application/toml; charset=utf-8",
            headers={"content-disposition": 'attachment; filename="leaf.toml"'},
        )

    async def status(self, request: Request) -> Response:
        return JSONResponse(
            {
                "solver": {
                    "workers": self.solver.size,
                    "replaced": self.solver.replaced,
                    "solve_seconds": _solver.SOLVE_SECONDS,
                },
                "gonio": self.runs.status(),
                "fits": self.fits,
            }
        )

    async def gonio_status(self, request: Request) -> Response:
        return JSONResponse(self.runs.status())

    async def gonio(self, request: Request) -> Response:
        body = await _body(request)
        if self.runs.too_busy():
            return _error(
                429,
                "too many goniophotometer runs waiting (allowed: "
                f"{self.runs.limits()['max_waiting']}): try again later",
            )
        job = await self._compute(self.runs.prepare, body)
        return GonioStream(self.runs, job)  # type: ignore[return-value]


async def _not_found(request: Request, exc: Exception) -> Response:
    status = getattr(exc, "status_code", 500)
    if status == 404:
        return _error(404, f"not found: {request.method} {request.url.path}")
    if status == 405:
        return _error(405, f"method not allowed: {request.method} {request.url.path}")
    return _error(status, getattr(exc, "detail", "error"))


async def _internal(request: Request, exc: Exception) -> Response:
    return _error(500, f"internal error: {type(exc).__name__}: {exc}")


def create_app(
    static_dir: str | os.PathLike[str] | None = None,
    allowed_hosts: tuple[str, ...] | None = LOOPBACK_NAMES,
    gonio_threads: int | None = None,
) -> Any:
    """The explorer as an ASGI application.

    ``static_dir``: the page's directory (default the built page shipped with the
    package); ``allowed_hosts``: the ``Host`` names accepted (``None``: any, for a
    server that listens beyond the loopback address); ``gonio_threads``: threads of
    each goniophotometer run (default all cores but one, which keeps the exact
    solver's redraws quick while a run goes on).
    """
    ex = Explorer(gonio_threads)
    root = Path(static_dir) if static_dir is not None else STATIC_DIR
    get = ["GET"]
    routes = [
        Route("/api/info", _api(ex.info), methods=get),
        Route("/api/models", _api(ex.models), methods=get),
        Route("/api/parameters/{model}", _api(ex.parameters), methods=get),
        Route("/api/presets", _api(ex.presets), methods=get),
        Route("/api/measured", _api(ex.measured_list), methods=get),
        Route("/api/measured/{id}", _api(ex.measured), methods=get),
        Route("/api/spectrum", _api(ex.spectrum), methods=["POST"]),
        Route("/api/invert", _api(ex.invert_info), methods=get),
        Route("/api/invert", _api(ex.invert), methods=["POST"]),
        Route("/api/leaf", _api(ex.leaf_upload), methods=["POST"]),
        Route("/api/leaf/toml", _api(ex.leaf_file), methods=["POST"]),
        Route("/api/status", _api(ex.status), methods=get),
        Route("/api/gonio", _api(ex.gonio_status), methods=get),
        Route("/api/gonio", _api(ex.gonio), methods=["POST"]),
        Route("/api/{rest:path}", _api(_no_route), methods=["GET", "POST", "HEAD"]),
        Route("/{path:path}", static_endpoint(root), methods=["GET", "HEAD"]),
    ]

    @contextlib.asynccontextmanager
    async def lifespan(app: Any):
        ex.solver.start()
        yield
        ex.runs.cancel_all()
        ex.solver.close()

    app = Starlette(
        routes=routes,
        exception_handlers={HTTPException: _not_found, Exception: _internal},
        lifespan=lifespan,
    )
    guard = Guard(app, allowed_hosts=allowed_hosts)
    guard.explorer = ex
    return guard


async def _disconnected(request: Request) -> None:
    """Returns when the client has gone (the body has been read before)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass


async def _no_route(request: Request) -> Response:
    return _error(404, f"not found: {request.method} {request.url.path}")
