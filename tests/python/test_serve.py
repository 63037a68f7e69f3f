"""``phyllo serve``'s JSON API, its static files and its bounds, against a server in a
child process on 127.0.0.1 (a free port, stopped by its PID): every endpoint with
good and bad input, the spectrum byte for byte the command line's, path traversal,
symbolic links, oversized bodies, hosts, and the goniophotometer runs' streaming,
cancellation and limits."""

from __future__ import annotations

import http.client
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import anyio
import pytest

import phyllo
from phyllo import _phyllo
from phyllo.serve import _gonio, _solver, create_app
from phyllo.serve._leaf import CHOICES, FLAGS
from phyllo.serve.loadtest import ServerProcess

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_JSON = (
    ROOT
    / "crates"
    / "phyllo-core"
    / "data"
    / "npsg"
    / "samples"
    / "lopex_0141_0142.json"
)
STATIC = ROOT / "python" / "phyllo" / "serve" / "static"


def _phyllo_cli() -> str:
    here = Path(sys.executable).parent / "phyllo"
    return str(here) if here.exists() else (shutil.which("phyllo") or "phyllo")


@pytest.fixture(scope="module")
def server():
    s = ServerProcess().start()
    yield s
    rc, err = s.stop()
    assert rc == 143 and err.strip() == "phyllo serve: stopped (SIGTERM)", (rc, err)


def request(server, method, path, body=None, headers=None, raw=None):
    """``(status, headers, body bytes)``; ``body`` a JSON value, ``raw`` bytes."""
    conn = http.client.HTTPConnection(*server.address, timeout=30)
    h = {"host": f"127.0.0.1:{server.address[1]}"}
    data = raw
    if body is not None:
        data = json.dumps(body).encode()
        h["content-type"] = "application/json"
    h.update(headers or {})
    conn.request(method, path, body=data, headers=h)
    r = conn.getresponse()
    out = r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    conn.close()
    return out


def error_of(server, method, path, body=None, **kw):
    status, headers, data = request(server, method, path, body, **kw)
    assert headers["content-type"] == "application/json", (status, data)
    return status, json.loads(data)["error"]


def core_message(fn):
    with pytest.raises(ValueError) as e:
        fn()
    return str(e.value)


# --- the parameter tables, presets, measured spectra ------------------------------


def test_info_gives_the_page_everything_it_starts_from(server):
    status, headers, data = request(server, "GET", "/api/info")
    info = json.loads(data)
    assert status == 200 and headers["content-type"] == "application/json"
    assert info["version"] == phyllo.__version__
    assert [m["name"] for m in info["models"]] == _phyllo.MODELS
    assert [p["name"] for p in info["presets"]] == [p["name"] for p in phyllo.presets()]
    assert {m["id"] for m in info["measured"]} >= {"soybean", "0141-0142"}
    assert info["limits"]["gonio"]["max_rays"] == _gonio.MAX_RAYS


def test_models_carry_the_cores_parameter_tables_as_they_are(server):
    models = json.loads(request(server, "GET", "/api/models")[2])
    for m in models:
        assert m["parameters"] == _phyllo.parameters(m["name"])
        leaf = phyllo.Leaf.preset(
            next(p["name"] for p in phyllo.presets() if p["model"] == m["name"])
        )
        assert m["wavelength_range_nm"] == list(leaf.wavelength_range_nm)
    abm97 = next(m for m in models if m["name"] == "abm97")
    assert abm97["default_wavelengths"] == "400:700:5"


def test_parameters_of_a_model_and_of_no_model(server):
    status, _, data = request(server, "GET", "/api/parameters/abmb")
    assert status == 200 and json.loads(data) == _phyllo.parameters("abmb")
    assert error_of(server, "GET", "/api/parameters/abm98") == (
        400,
        core_message(lambda: _phyllo.parameters("abm98")),
    )


def test_presets_carry_their_leaves(server):
    presets = json.loads(request(server, "GET", "/api/presets")[2])
    for p in presets:
        assert p["leaf"] == phyllo.Leaf.preset(p["name"]).to_dict()


def test_measured_spectra_list_and_data(server):
    listed = json.loads(request(server, "GET", "/api/measured")[2])
    assert all(set(m) == {"id", "name", "provenance"} for m in listed)
    status, _, data = request(server, "GET", "/api/measured/soybean")
    soy = json.loads(data)
    assert status == 200 and soy["name"] == "LOPEX93 soybean 0116"
    assert len(soy["wavelength_nm"]) == 2101 and soy["wavelength_nm"][0] == 400.0
    i = soy["wavelength_nm"].index(550.0)
    assert (soy["reflectance"][i], soy["transmittance"][i]) == (0.128, 0.159)
    status, message = error_of(server, "GET", "/api/measured/oak")
    assert status == 400 and message.startswith(
        'unknown measured spectrum: "oak" (allowed: 0141-0142'
    )


def test_the_choices_and_flags_the_page_offers_are_the_cores():
    for model, choices in CHOICES.items():
        preset = next(p["name"] for p in phyllo.presets() if p["model"] == model)
        leaf = phyllo.Leaf.preset(preset)
        for key, values in choices.items():
            for v in values:
                assert leaf.replace(**{key: v}).to_dict()[key] == v
            message = core_message(
                lambda k=key, leaf=leaf: leaf.replace(**{k: "none-such"})
            )
            assert all(f"`{v}`" in message for v in values), message
        for key in FLAGS[model]:
            assert leaf.replace(**{key: False}).to_dict()[key] is False


def test_the_incidence_range_the_page_offers_is_the_cores(soybean):
    for ok in (0.0, 89.99):
        phyllo.spectrum(
            soybean, incidence_deg=ok, wavelengths_nm=[550], estimator="exact"
        )
    for bad in (-0.001, 90.0):
        core_message(
            lambda bad=bad: phyllo.spectrum(
                soybean, incidence_deg=bad, wavelengths_nm=[550], estimator="exact"
            )
        )


# --- the spectrum ----------------------------------------------------------------


def _cli_text(args):
    out = subprocess.run(
        [_phyllo_cli(), "spectrum", *args, "--estimator", "exact"],
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout


@pytest.mark.parametrize(
    "body, args",
    [
        (
            {"preset": "soybean-1997", "side": "both"},
            ["--preset", "soybean-1997", "--side", "both"],
        ),
        (
            {
                "preset": "soybean-0219",
                "wavelengths": "400:2500:50",
                "incidence": 20,
                "source": "collimated",
                "side": "abaxial",
            },
            [
                "--preset",
                "soybean-0219",
                "--wavelengths",
                "400:2500:50",
                "--incidence",
                "20",
                "--source",
                "collimated",
                "--side",
                "abaxial",
            ],
        ),
        (
            {
                "preset": "corn-0141",
                "wavelengths": [450, 550.5, 680],
                "grid": 16,
                "format": "csv",
            },
            [
                "--preset",
                "corn-0141",
                "--wavelengths",
                "450,550.5,680",
                "--grid",
                "16",
                "--format",
                "csv",
            ],
        ),
    ],
)
def test_the_spectrum_is_what_the_command_line_prints(server, body, args):
    status, headers, data = request(server, "POST", "/api/spectrum", body)
    assert status == 200, data
    fmt = body.get("format", "json")
    if "--format" not in args:
        args = [*args, "--format", "json"]
    assert data.decode() == _cli_text(args)
    assert headers["content-type"].startswith(
        "application/json" if fmt == "json" else "text/csv"
    )
    assert headers["server-timing"].startswith("solve;dur=")


def test_a_leaf_object_is_a_leaf_file(server, tmp_path):
    leaf = phyllo.Leaf.preset("soybean-1997").replace(chlorophyll_ug_cm2=20.5).to_dict()
    status, _, data = request(
        server, "POST", "/api/spectrum", {"leaf": leaf, "side": "both"}
    )
    assert status == 200
    status, headers, toml = request(server, "POST", "/api/leaf/toml", {"leaf": leaf})
    assert (
        status == 200
        and headers["content-disposition"] == 'attachment; filename="leaf.toml"'
    )
    f = tmp_path / "leaf.toml"
    f.write_bytes(toml)
    assert phyllo.Leaf.from_file(f).to_dict() == leaf
    assert data.decode() == _cli_text(
        ["--leaf", str(f), "--side", "both", "--format", "json"]
    )


def test_every_presets_leaf_file_reads_back_to_the_preset(server):
    for p in phyllo.presets():
        status, _, toml = request(
            server, "POST", "/api/leaf/toml", {"preset": p["name"]}
        )
        assert status == 200
        assert phyllo.Leaf.from_toml(toml.decode()) == phyllo.Leaf.preset(p["name"])


SOY = phyllo.Leaf.preset("soybean-1997")
SOY_DICT = SOY.to_dict()
#: A request the exact solver takes minutes over (about 0.9 s per wavelength for both
#: faces of ABM-U on its finest grid).
SLOW = {"preset": "corn-0141", "side": "both", "wavelengths": "400:2500:1", "grid": 256}


@pytest.mark.parametrize(
    "body, expected",
    [
        (
            {"preset": "soybean-1997", "side": "up"},
            lambda: phyllo.spectrum(SOY, side="up", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": "300:700:5"},
            lambda: phyllo.spectrum(SOY, wavelengths_nm="300:700:5", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": "abc"},
            lambda: phyllo.spectrum(SOY, wavelengths_nm="abc", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": []},
            lambda: phyllo.spectrum(SOY, wavelengths_nm=[], estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "incidence": 90},
            lambda: phyllo.spectrum(SOY, incidence_deg=90, estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "incidence": "x"},
            lambda: phyllo.spectrum(SOY, incidence_deg="x", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "source": "laser"},
            lambda: phyllo.spectrum(SOY, source="laser", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "grid": 7},
            lambda: phyllo.spectrum(SOY, grid=7, estimator="exact"),
        ),
        ({"preset": "oak"}, lambda: phyllo.Leaf.preset("oak")),
        (
            {"leaf": {**SOY_DICT, "chlorophyll_ug_cm2": 400}},
            lambda: SOY.replace(chlorophyll_ug_cm2=400),
        ),
        (
            {"leaf": {**SOY_DICT, "chlorophyll_ug_cm2": "a"}},
            lambda: SOY.replace(chlorophyll_ug_cm2="a"),
        ),
        (
            {"leaf": {**SOY_DICT, "colour": "green"}},
            lambda: phyllo.Leaf(**{**SOY_DICT, "colour": "green"}),
        ),
        (
            {"leaf": {**SOY_DICT, "model": "abm98"}},
            lambda: phyllo.Leaf(**{**SOY_DICT, "model": "abm98"}),
        ),
        (
            {"leaf": {"model": "abm97", "eta_c": 1.6}},
            lambda: phyllo.Leaf(model="abm97", eta_c=1.6),
        ),
    ],
)
def test_bad_input_is_400_with_the_cores_message(server, body, expected):
    assert error_of(server, "POST", "/api/spectrum", body) == (
        400,
        core_message(expected),
    )


@pytest.mark.parametrize(
    "body, message",
    [
        (
            {"preset": "soybean-1997", "estimator": "analog"},
            (
                'invalid estimator: "analog" (allowed: exact; Monte Carlo runs are the '
                "goniophotometer's, POST /api/gonio)"
            ),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": "400:2500:0.5"},
            (
                'invalid wavelengths: "400:2500:0.5" (allowed: at most 2101 wavelengths a request '
                "in phyllo serve; 4201 asked)"
            ),
        ),
        (
            {"preset": "soybean-1997", "rays": 10},
            (
                'invalid request key: "rays" (allowed: leaf, preset, side, wavelengths, source, '
                "incidence, estimator, grid, format)"
            ),
        ),
        (
            {"preset": "soybean-1997", "format": "xml"},
            'invalid format: "xml" (allowed: json or csv)',
        ),
        (
            {"preset": "soybean-1997", "leaf": SOY_DICT},
            (
                'invalid request: give the leaf as exactly one of "preset" (a name) and "leaf" (an '
                'object of leaf-file keys with "model")'
            ),
        ),
        (
            {},
            (
                'invalid request: give the leaf as exactly one of "preset" (a name) and "leaf" '
                '(an object of leaf-file keys with "model")'
            ),
        ),
        (
            {"leaf": {"eta_c": 1.6}},
            "leaf: missing key `model` (one of abm97, abm97-reduced, abmb, abmu)",
        ),
        (
            {"leaf": {"model": 5}},
            "unknown model: 5 (allowed: abm97, abm97-reduced, abmb, abmu)",
        ),
        (
            {"leaf": [1, 2]},
            'invalid leaf: [1, 2] (allowed: an object of leaf-file keys with "model")',
        ),
        ({"preset": 3}, "invalid preset: 3 (allowed: a preset's name)"),
        ([1], "invalid request body: [1] (allowed: a JSON object)"),
    ],
)
def test_the_servers_own_refusals_are_one_line(server, body, message):
    assert error_of(server, "POST", "/api/spectrum", body) == (400, message)


def test_a_body_that_is_not_json_is_400(server):
    status, message = error_of(
        server,
        "POST",
        "/api/spectrum",
        raw=b"{not json",
        headers={"content-type": "application/json"},
    )
    assert status == 400 and message.startswith("invalid request body: not JSON (")


def test_no_input_is_a_500(server):
    """Odd values in every key: each answer is 200 or 400 with one line."""
    odd = [None, True, -1, 0, 1e308, "", "x", [], [None], {}, {"a": 1}, "NaN", 2**70]
    keys = ["side", "wavelengths", "source", "incidence", "grid", "estimator", "format"]
    for i, key in enumerate(keys):
        for v in odd:
            status, _, data = request(
                server, "POST", "/api/spectrum", {"preset": "soybean-1997", key: v}
            )
            assert status in (200, 400), (key, v, status, data)
            if status == 400:
                message = json.loads(data)["error"]
                assert message and "\n" not in message
    for v in odd:
        leaf = {**SOY_DICT, "ob": v}
        status, _, data = request(server, "POST", "/api/spectrum", {"leaf": leaf})
        assert status == (200 if v == 0 else 400), (v, data)


# --- leaf files ------------------------------------------------------------------


def test_an_uploaded_leaf_file_becomes_a_leaf(server):
    text = (ROOT / "tests" / "python" / "conftest.py").read_text()
    toml = text.split('SOYBEAN_TOML = """\\\n', 1)[1].split('"""', 1)[0]
    status, _, data = request(
        server, "POST", "/api/leaf", {"text": toml, "filename": "soy.toml"}
    )
    assert status == 200
    assert json.loads(data) == {"leaf": SOY_DICT, "filename": "soy.toml"}
    sample = SAMPLE_JSON.read_text()
    status, _, data = request(
        server,
        "POST",
        "/api/leaf",
        {"text": sample, "filename": "s.json", "model": "abmu"},
    )
    assert (
        json.loads(data)["leaf"]
        == phyllo.Leaf.from_file(SAMPLE_JSON, model="abmu").to_dict()
    )


def test_an_uploaded_file_never_leaves_the_temporary_directory(server, tmp_path):
    before = set(Path(tempfile.gettempdir()).glob("phyllo-serve-*"))
    name = "../../../" + str(tmp_path / "planted.toml")
    status, message = error_of(
        server,
        "POST",
        "/api/leaf",
        {"text": 'model = "abm97"\neta_c = ', "filename": name},
    )
    assert status == 400
    assert message == core_message(
        lambda: phyllo.Leaf.from_toml('model = "abm97"\neta_c = ', "planted.toml")
    )
    assert not (tmp_path / "planted.toml").exists()
    status, message = error_of(
        server,
        "POST",
        "/api/leaf",
        {"text": SAMPLE_JSON.read_text(), "filename": "a/b\\c.json"},
    )
    named = tmp_path / "c.json"
    shutil.copy(SAMPLE_JSON, named)
    expected = core_message(lambda: phyllo.Leaf.from_file(named))
    assert status == 400 and message == expected.replace(str(named), "c.json")
    assert tempfile.gettempdir() not in message
    assert set(Path(tempfile.gettempdir()).glob("phyllo-serve-*")) == before


@pytest.mark.parametrize(
    "body, message",
    [
        ({"text": 5}, "invalid text: 5 (allowed: the leaf file's text)"),
        ({"text": "", "model": 1}, "invalid model: 1 (allowed: abmb or abmu)"),
        (
            {"text": "", "path": "/etc/passwd"},
            'invalid request key: "path" (allowed: text, filename, model)',
        ),
    ],
)
def test_bad_uploads_are_400(server, body, message):
    assert error_of(server, "POST", "/api/leaf", body) == (400, message)


def test_a_bad_leaf_gets_no_leaf_file(server):
    status, message = error_of(
        server, "POST", "/api/leaf/toml", {"leaf": {**SOY_DICT, "eta_c": 0.5}}
    )
    assert status == 400 and message == core_message(lambda: SOY.replace(eta_c=0.5))
    status, message = error_of(
        server, "POST", "/api/leaf/toml", {"preset": "soybean-1997", "x": 1}
    )
    assert status == 400 and message.startswith('invalid request key: "x"')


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


async def _asgi(app, method, path, body=b"", content_type=b"application/json"):
    """One request to an ASGI app in this process: ``(status, body)``."""
    sent = False
    out = {"status": None, "body": b""}

    async def receive():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        await anyio.sleep_forever()

    async def send(message):
        if message["type"] == "http.response.start":
            out["status"] = message["status"]
        elif message["type"] == "http.response.body":
            out["body"] += message.get("body", b"")

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": method,
        "scheme": "http",
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "root_path": "",
        "client": ("127.0.0.1", 1),
        "server": ("127.0.0.1", 1),
        "headers": [(b"host", b"127.0.0.1:1"), (b"content-type", content_type)],
    }
    await app(scope, receive, send)
    return out["status"], out["body"]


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
    body = json.dumps(SLOW).encode()
    with socket.create_connection(server.address, timeout=30) as s:
        s.sendall(
            b"POST /api/spectrum HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\n"
            + f"Content-Length: {len(body)}\r\n\r\n".encode()
            + body
        )
        time.sleep(0.3)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5:
        solver = json.loads(request(server, "GET", "/api/status")[2])["solver"]
        if solver["replaced"] > before:
            break
        time.sleep(0.05)
    assert solver["replaced"] == before + 1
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


# --- the page's files and the guard ----------------------------------------------


def test_the_page_and_its_bundle_are_served_with_a_strict_policy(server):
    status, headers, data = request(server, "GET", "/")
    assert status == 200 and headers["content-type"] == "text/html; charset=utf-8"
    assert data == (STATIC / "index.html").read_bytes()
    assert "script-src 'self'" in headers["content-security-policy"]
    assert headers["x-content-type-options"] == "nosniff"
    for name, ctype in (
        ("explorer.js", "text/javascript"),
        ("explorer.css", "text/css"),
    ):
        status, headers, data = request(server, "GET", f"/{name}")
        assert status == 200 and headers["content-type"].startswith(ctype)
        assert data == (STATIC / name).read_bytes()
    status, headers, data = request(server, "HEAD", "/explorer.js")
    assert status == 200 and data == b""
    assert int(headers["content-length"]) == (STATIC / "explorer.js").stat().st_size
    assert error_of(server, "GET", "/nothing.js") == (404, "not found: /nothing.js")
    assert error_of(server, "GET", "/api/nothing")[0] == 404
    assert error_of(server, "DELETE", "/api/spectrum", {})[0] == 405


TRAVERSALS = [
    "/../pyproject.toml",
    "/../../../../etc/passwd",
    "/%2e%2e/%2e%2e/pyproject.toml",
    "/..%2f..%2fpyproject.toml",
    "/..%2F..%2Fetc%2Fpasswd",
    "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
    "/..%5c..%5cpyproject.toml",
    "/..\\..\\pyproject.toml",
    "/%252e%252e/%252e%252e/pyproject.toml",
    "/index.html/../../pyproject.toml",
    "/./index.html",
    "//etc/passwd",
    "/%00index.html",
    "/index.html%00.js",
    "/api/../../pyproject.toml",
    "/%c0%ae%c0%ae/pyproject.toml",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_paths_that_would_leave_the_directory_are_refused(server, path):
    status, headers, data = request(server, "GET", path)
    assert status in (400, 404), (path, status)
    assert headers["content-type"] == "application/json"
    assert b"[project]" not in data and b"root:" not in data


def test_symbolic_links_are_not_followed(tmp_path):
    static = tmp_path / "static"
    (static / "sub").mkdir(parents=True)
    (static / "index.html").write_text("<!doctype html><title>t</title>")
    (static / "sub" / "real.txt").write_text("inside")
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "key.txt").write_text("outside")
    os.symlink(secret / "key.txt", static / "link.txt")
    os.symlink(secret, static / "dir")
    os.symlink(static / "sub" / "real.txt", static / "inner.txt")
    with ServerProcess("--static-dir", str(static)) as s:
        assert request(s, "GET", "/sub/real.txt")[:3:2] == (200, b"inside")
        for path in ("/link.txt", "/dir/key.txt", "/inner.txt", "/dir", "/sub"):
            status, _, data = request(s, "GET", path)
            assert status == 404 and b"outside" not in data and b"inside" not in data, (
                path
            )


def test_bodies_over_the_bound_are_413(server):
    from phyllo.serve._guard import MAX_BODY_BYTES

    too_big = b"{" + b" " * MAX_BODY_BYTES + b"}"
    status, message = error_of(
        server,
        "POST",
        "/api/spectrum",
        raw=too_big,
        headers={"content-type": "application/json"},
    )
    assert status == 413
    assert (
        message
        == f"invalid request body: {len(too_big)} bytes (allowed: at most {MAX_BODY_BYTES} bytes)"
    )
    # Chunked, with no length to refuse it by in advance: counted as it arrives.
    conn = http.client.HTTPConnection(*server.address, timeout=30)
    chunks = (b" " * 65536 for _ in range(MAX_BODY_BYTES // 65536 + 2))
    conn.request(
        "POST",
        "/api/spectrum",
        body=chunks,
        encode_chunked=True,
        headers={"content-type": "application/json", "host": "127.0.0.1"},
    )
    r = conn.getresponse()
    assert r.status == 413
    assert json.loads(r.read())["error"] == (
        f"invalid request body: more bytes (allowed: at most {MAX_BODY_BYTES} bytes)"
    )
    conn.close()
    # The server goes on.
    assert (
        request(server, "POST", "/api/spectrum", {"preset": "soybean-1997"})[0] == 200
    )


def test_a_post_must_be_json(server):
    status, message = error_of(
        server,
        "POST",
        "/api/spectrum",
        raw=b"preset=soybean-1997",
        headers={"content-type": "text/plain"},
    )
    assert (status, message) == (
        415,
        'invalid Content-Type: "text/plain" (allowed: application/json)',
    )


def test_only_the_loopback_names_are_hosts(server):
    port = server.address[1]
    for host in (f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}"):
        assert request(server, "GET", "/api/presets", headers={"host": host})[0] == 200
    status, message = error_of(
        server, "GET", "/api/presets", headers={"host": "attacker.example:80"}
    )
    assert status == 400 and message.startswith('invalid Host: "attacker.example:80"')


# --- the command line ------------------------------------------------------------


def test_another_host_is_the_users_choice_and_the_first_line_says_so():
    with ServerProcess("--host", "0.0.0.0") as s:
        assert "listening on 0.0.0.0, NOT only this machine" in s.first_line
        assert "without a password" in s.first_line
        status, _, _ = request(
            s, "GET", "/api/presets", headers={"host": "leaf-lab.example:8765"}
        )
        assert status == 200


def test_sigint_stops_it_in_one_line():
    s = ServerProcess().start()
    os.kill(s.pid, signal.SIGINT)
    s.proc.wait(30)
    rc, err = s.stop()
    assert (rc, err) == (130, "phyllo serve: stopped (SIGINT)\n")


def test_open_hands_the_address_to_the_browser(tmp_path):
    opened = tmp_path / "opened"
    script = tmp_path / "browser.py"
    script.write_text(f"import sys; open({str(opened)!r}, 'w').write(sys.argv[1])\n")
    env = {**os.environ, "BROWSER": f"{sys.executable} {script} %s"}
    s = ServerProcess("--open", env=env).start()
    try:
        t0 = time.monotonic()
        while not opened.exists() and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert opened.read_text() == s.url + "/"
    finally:
        s.stop()


def test_the_default_is_the_loopback_address(server):
    assert (
        server.first_line
        == f"phyllo serve: the leaf explorer at {server.url}/ (Ctrl-C stops it)"
    )
    assert server.url.startswith("http://127.0.0.1:")


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--port", "70000"],
            "phyllo serve: invalid --port: '70000' (allowed: an integer from 0 to 65535; 0 picks a free one)",
        ),
        (
            ["--port", "x"],
            "phyllo serve: invalid --port: 'x' (allowed: an integer from 0 to 65535; 0 picks a free one)",
        ),
        (["--colour"], "phyllo serve: unrecognized arguments: --colour"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args, message):
    r = subprocess.run(
        [sys.executable, "-m", "phyllo.serve", *args],
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stdout == ""
    assert (
        r.stderr.strip().endswith(message.split("phyllo serve: ")[1])
        and r.stderr.count("\n") == 1
    )


def test_a_port_in_use_is_refused_in_one_line(server):
    port = str(server.address[1])
    r = subprocess.run(
        [sys.executable, "-m", "phyllo.serve", "--port", port],
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert r.stderr.startswith(
        f"phyllo serve: invalid --host/--port: 127.0.0.1:{port} (allowed: "
    )


def test_the_committed_page_is_the_build_of_tools_explorer():
    explorer = ROOT / "tools" / "explorer"
    if (
        shutil.which("node") is None
        or not (explorer / "node_modules" / "esbuild").is_dir()
    ):
        pytest.skip(
            "node or tools/explorer/node_modules (npm ci --prefix tools/explorer) is missing"
        )
    r = subprocess.run(
        ["node", "build.mjs", "--check"],
        cwd=explorer,
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
