"""``phyllo serve``, against a server in a child process on 127.0.0.1 (a free
port, stopped by its PID): the goniophotometer runs: streaming, agreement with the exact solver, cancellation and limits."""

from __future__ import annotations

import json
import socket
import time

import anyio
import pytest

import phyllo
from phyllo.serve import _gonio, _solver, create_app
from serve_common import (
    SLOW,
    SOY,
    SOY_DICT,
    _asgi,
    _post_and_leave,
    core_message,
    error_of,
    request,
)

# --- the goniophotometer runs ----------------------------------------------------


def _lines(data: bytes):
    return [json.loads(x) for x in data.decode().splitlines() if x.strip()]


def test_a_gonio_run_streams_its_estimate_and_agrees_with_the_exact_solver(server):
    body = {
        "preset": "soybean-1997",
        "wavelength": 550,
        "incidence": 30,
        "rays": 400_000,
    }
    status, headers, data = request(server, "POST", "/api/gonio", body)
    assert status == 200 and headers["content-type"] == "application/x-ndjson"
    lines = _lines(data)
    assert lines[0]["type"] == "queued"
    assert lines[-1]["type"] == "done" and lines[-1]["stopped"] is None
    assert all(x["type"] == "progress" for x in lines[1:-1]) and len(lines) >= 3
    done = lines[-1]
    assert done["rays"] == done["rays_requested"] == 400_000
    r = done["result"]
    assert len(r["angle_deg"]) == len(r["brdf"]) == len(r["btdf_se"]) == 20
    exact = phyllo.spectrum(
        SOY,
        wavelengths_nm=[550],
        incidence_deg=30,
        source="collimated",
        estimator="exact",
    )["adaxial"]
    assert abs(r["reflectance"] - exact.reflectance[0]) < 4 * r["reflectance_se"]
    assert abs(r["transmittance"] - exact.transmittance[0]) < 4 * r["transmittance_se"]
    status, _, data = request(server, "GET", "/api/gonio")
    assert json.loads(data)["recent"][0]["status"] == "done"


@pytest.mark.parametrize(
    "body, expected",
    [
        (
            {"preset": "soybean-1997", "wavelength": 3000},
            lambda: phyllo.goniophotometer(SOY, wavelength_nm=3000, rays=1),
        ),
        (
            {"preset": "soybean-1997", "incidence": 95},
            lambda: phyllo.goniophotometer(SOY, incidence_deg=95, rays=1),
        ),
        (
            {"preset": "soybean-1997", "source": "laser"},
            lambda: phyllo.goniophotometer(SOY, source="laser", rays=1),
        ),
        ({"leaf": {**SOY_DICT, "ob": -1}}, lambda: SOY.replace(ob=-1)),
    ],
)
def test_bad_gonio_input_is_400_with_the_cores_message(server, body, expected):
    assert error_of(server, "POST", "/api/gonio", body) == (400, core_message(expected))


@pytest.mark.parametrize(
    "body, message",
    [
        (
            {"preset": "soybean-1997", "rays": 0},
            "invalid rays: 0 (allowed: an integer from 1 to 10000000 in phyllo serve)",
        ),
        (
            {"preset": "soybean-1997", "rays": 10**8},
            "invalid rays: 100000000 (allowed: an integer from 1 to 10000000 in phyllo serve)",
        ),
        (
            {"preset": "soybean-1997", "rays": 1.5},
            "invalid rays: 1.5 (allowed: an integer from 1 to 10000000 in phyllo serve)",
        ),
        (
            {"preset": "soybean-1997", "side": "both"},
            'invalid side: "both" (allowed: adaxial or abaxial)',
        ),
        (
            {"preset": "soybean-1997", "wavelength": [550]},
            "invalid wavelength: [550] (allowed: a number)",
        ),
        (
            {"preset": "soybean-1997", "seed": 1},
            (
                'invalid request key: "seed" (allowed: leaf, preset, side, wavelength, incidence, '
                "source, rays)"
            ),
        ),
    ],
)
def test_the_gonio_bounds_are_refused_in_one_line(server, body, message):
    assert error_of(server, "POST", "/api/gonio", body) == (400, message)


def test_a_gonio_run_stops_when_its_client_goes_away(server):
    body = json.dumps({"preset": "soybean-0219", "rays": _gonio.MAX_RAYS}).encode()
    with socket.create_connection(server.address, timeout=30) as s:
        s.sendall(
            b"POST /api/gonio HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            + f"Content-Length: {len(body)}\r\n\r\n".encode()
            + body
        )
        got = b""
        while b'"type": "progress"' not in got:
            got += s.recv(65536)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5:
        status = json.loads(request(server, "GET", "/api/gonio")[2])
        if (
            not status["running"]
            and status["recent"]
            and status["recent"][0]["status"] == "cancelled"
        ):
            break
        time.sleep(0.05)
    gone = status["recent"][0]
    assert gone["status"] == "cancelled" and gone["rays"] < _gonio.MAX_RAYS
    assert time.monotonic() - t0 < 2.0


def test_a_gonio_run_is_bounded_in_time(monkeypatch):
    monkeypatch.setattr(_gonio, "MAX_SECONDS", 0.4)
    body = json.dumps({"preset": "soybean-1997", "rays": _gonio.MAX_RAYS}).encode()
    t0 = time.monotonic()
    status, data = anyio.run(_asgi, create_app(), "POST", "/api/gonio", body)
    assert status == 200 and time.monotonic() - t0 < 3
    done = _lines(data)[-1]
    assert done["type"] == "done" and done["rays"] < _gonio.MAX_RAYS
    assert done["stopped"] == f"time limit (0.4 s) after {done['rays']} rays"


def test_a_spectrum_is_bounded_in_time(monkeypatch):
    """The exact solver's cost grows steeply with its grid (256 cells, both faces,
    2101 wavelengths of ABM-U: about half an hour): past the bound the worker is
    killed and replaced."""
    monkeypatch.setattr(_solver, "SOLVE_SECONDS", 0.5)
    app = create_app()
    body = json.dumps(SLOW).encode()
    try:
        t0 = time.monotonic()
        status, data = anyio.run(_asgi, app, "POST", "/api/spectrum", body)
        assert time.monotonic() - t0 < 5
        assert status == 400
        assert json.loads(data)["error"] == (
            "spectrum: the exact solver ran past 0.5 s, the bound of phyllo serve "
            "(large lobe exponents such as ob = 1000 make it slow; phyllo spectrum has "
            "no bound)"
        )
        assert app.explorer.solver.replaced == 1
        ok = json.dumps({"preset": "soybean-1997"}).encode()
        assert anyio.run(_asgi, app, "POST", "/api/spectrum", ok)[0] == 200
    finally:
        app.explorer.solver.close()


def test_a_slow_spectrum_stops_when_its_client_goes_away(server):
    before = json.loads(request(server, "GET", "/api/status")[2])["solver"]["replaced"]
    status = _post_and_leave(server, "/api/spectrum", SLOW, before)
    assert status["solver"]["replaced"] == before + 1
    t1 = time.monotonic()
    assert (
        request(server, "POST", "/api/spectrum", {"preset": "soybean-1997"})[0] == 200
    )
    assert time.monotonic() - t1 < 5


def test_too_many_waiting_gonio_runs_are_429(monkeypatch):
    monkeypatch.setattr(_gonio, "MAX_WAITING", 0)
    body = json.dumps({"preset": "soybean-1997", "rays": 10}).encode()
    status, data = anyio.run(_asgi, create_app(), "POST", "/api/gonio", body)
    assert status == 429
    assert json.loads(data)["error"] == (
        "too many goniophotometer runs waiting (allowed: 0): try again later"
    )
