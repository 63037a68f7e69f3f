"""``phyllo serve``'s JSON API, its static files and its bounds, against a server in a
child process on 127.0.0.1 (a free port, stopped by its PID): every endpoint with
good and bad input, the spectrum byte for byte the command line's, the fits
phyllo.invert's, path traversal, symbolic links, oversized bodies, hosts, and the
goniophotometer runs' streaming, cancellation and limits."""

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
from phyllo.invert import DEFAULT_FREE, parameters
from phyllo.measured import lopex, measured_spectrum, parse_measured
from phyllo.serve import _gonio, _invert, _solver, create_app
from phyllo.serve._leaf import CHOICES, FLAGS
from phyllo.serve._measured import measured as serve_measured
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


@pytest.mark.parametrize(
    "preset, changes",
    [
        (
            "soybean-0219",
            [
                {"chlorophyll_a_g_cm3": 0.003},
                {"thickness_m": 2e-4},
                {"cuticle_undulations": 7.0},
                {"carotenoids_g_cm3": 0.002},
            ],
        ),
        (
            "soybean-1997",
            [
                {"chlorophyll_ug_cm2": 20.0},
                {"ob": 6.0},
                {"mesophyll_thickness_cm": 0.01},
            ],
        ),
    ],
)
def test_a_kept_geometry_gives_the_command_lines_spectrum(
    server, tmp_path, preset, changes
):
    # Slider moves one after another, as the page sends them: an absorber or a
    # thickness reuses the solver worker's prepared geometry, an index or a lobe
    # prepares another; every answer is the command line's text for its leaf.
    leaf = phyllo.Leaf.preset(preset).to_dict()
    for i, change in enumerate(changes):
        leaf.update(change)
        status, _, data = request(
            server, "POST", "/api/spectrum", {"leaf": leaf, "side": "both"}
        )
        assert status == 200, data
        f = tmp_path / f"leaf{i}.toml"
        f.write_bytes(request(server, "POST", "/api/leaf/toml", {"leaf": leaf})[2])
        assert data.decode() == _cli_text(
            ["--leaf", str(f), "--side", "both", "--format", "json"]
        ), change


def test_a_pigment_change_is_solved_on_the_kept_geometry(monkeypatch):
    from phyllo._geometry_cache import GeometryCache
    from phyllo.serve import _spectrum

    cache = GeometryCache(2)
    monkeypatch.setattr(_spectrum, "GEOMETRIES", cache)
    leaf = phyllo.Leaf.preset("soybean-0219").to_dict()
    first, _ = _spectrum.spectrum_text({"leaf": leaf, "wavelengths": "500:900:100"})
    [kept] = cache.kept()
    leaf["chlorophyll_a_g_cm3"] = 0.002
    second, _ = _spectrum.spectrum_text({"leaf": leaf, "wavelengths": "500:900:100"})
    assert len(cache) == 1 and cache.kept()[0] is kept
    fresh = phyllo.spectrum(
        phyllo.Leaf.preset("soybean-0219").replace(chlorophyll_a_g_cm3=0.002),
        estimator="exact",
        wavelengths_nm="500:900:100",
    )
    assert second == _phyllo.format_result("spectrum", fresh.to_json(), "json")
    assert second != first
    leaf["cuticle_undulations"] = 9.0
    _spectrum.spectrum_text({"leaf": leaf, "wavelengths": "500:900:100"})
    assert len(cache) == 2 and cache.kept()[0] is kept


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
            "leaf: missing key `model` (one of abm97, abm97-reduced, abmb, abmu, dorsiventral)",
        ),
        (
            {"leaf": {"model": 5}},
            "unknown model: 5 (allowed: abm97, abm97-reduced, abmb, abmu, dorsiventral)",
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


def _post_and_leave(server, path, body, replaced_before):
    """POST ``body`` to ``path`` and close the connection before the answer, as a
    page that stops waiting does; then ``/api/status`` once the solver has replaced
    its worker (or after 5 s)."""
    data = json.dumps(body).encode()
    with socket.create_connection(server.address, timeout=30) as s:
        s.sendall(
            f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n".encode()
            + b"Content-Type: application/json\r\n"
            + f"Content-Length: {len(data)}\r\n\r\n".encode()
            + data
        )
        time.sleep(0.3)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5:
        status = json.loads(request(server, "GET", "/api/status")[2])
        if status["solver"]["replaced"] > replaced_before:
            break
        time.sleep(0.05)
    return status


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


# --- fits ------------------------------------------------------------------------

#: A fit of the shipped LOPEX93 soybean on a coarse grid: 106 wavelengths, ABM-B's
#: default four free parameters, well under a second.
SOY_FIT = {
    "measured": "soybean",
    "preset": "soybean-0219",
    "wavelengths": "400:2500:20",
}


def _fit(server, body):
    status, headers, data = request(server, "POST", "/api/invert", body)
    assert status == 200, data
    assert headers["content-type"] == "application/json"
    assert headers["server-timing"].startswith("fit;dur=")
    return json.loads(data)


def test_the_fit_tables_are_phyllo_inverts_own(server):
    info = json.loads(request(server, "GET", "/api/info")[2])["invert"]
    assert info == json.loads(request(server, "GET", "/api/invert")[2])
    assert set(info["models"]) == set(_phyllo.MODELS)
    for model, entry in info["models"].items():
        assert [p["key"] for p in entry["parameters"]] == [
            p.key for p in parameters(model)
        ]
        for got, p in zip(entry["parameters"], parameters(model)):
            assert (got["unit"], tuple(got["bounds"]), got["geometry"]) == (
                p.unit,
                p.bounds,
                p.geometry,
            )
        assert entry["default_free"] == list(DEFAULT_FREE[model])
    assert info["limits"]["wavelengths"] == _invert.MAX_FIT_WAVELENGTHS
    assert info["limits"]["free"] == _invert.MAX_FREE
    assert info["limits"]["starts"] == 1
    assert info["unavailable"] is None


def test_a_fit_to_lopex_soybean_recovers_its_contents_with_uncertainties(server):
    t0 = time.monotonic()
    fit = _fit(server, SOY_FIT)
    print(f"fit of LOPEX93 soybean, 106 wavelengths: {time.monotonic() - t0:.2f} s")
    assert fit["model"] == "abmb" and fit["free"] == list(DEFAULT_FREE["abmb"])
    assert fit["converged"] and fit["status"] > 0
    assert fit["name"] == "LOPEX93 soybean 0116"
    values, sd = fit["values"], fit["uncertainty"]
    # LOPEX93 soybean: a green leaf, ~40 ug/cm^2 of chlorophyll, ~0.008 cm of water.
    assert 25 < values["chlorophyll_ab_ug_cm2"] < 55
    assert 0.005 < values["water_cm"] < 0.012
    assert 0.0005 < values["dry_matter_g_cm2"] < 0.005
    # One standard deviation each: a few percent for chlorophyll, water and dry
    # matter; carotenoids, which chlorophyll's absorption hides, much less certain.
    for k in ("chlorophyll_ab_ug_cm2", "water_cm", "dry_matter_g_cm2"):
        assert 0 < sd[k] < 0.1 * values[k], k
    assert 0 < sd["carotenoids_ug_cm2"] < 10
    assert fit["rms"]["reflectance"] < 0.03 and fit["rms"]["transmittance"] < 0.03
    rows = {p["key"]: p for p in fit["parameters"]}
    assert list(rows) == fit["free"]
    assert (
        rows["water_cm"]["unit"] == "cm"
        and rows["water_cm"]["value"] == values["water_cm"]
    )
    assert rows["water_cm"]["uncertainty"] == sd["water_cm"]
    assert not any(p["at_bound"] for p in rows.values())
    res = fit["results"][0]
    assert res["side"] == "adaxial"
    assert res["wavelength_nm"] == [400.0 + 20 * i for i in range(106)]
    # The fit is phyllo.invert's of the same measured spectrum and start.
    m = lopex("soybean")
    own = phyllo.invert(
        m, start="soybean-0219", wavelengths_nm=res["wavelength_nm"], starts=1
    )
    for k in fit["free"]:
        assert values[k] == pytest.approx(own.values[k], rel=1e-9)
        assert sd[k] == pytest.approx(own.uncertainty[k], rel=1e-6)
    # The fitted leaf, as the page's sliders take it, draws the fitted spectrum.
    assert phyllo.Leaf(**fit["leaf"]) == own.leaf
    spec = json.loads(
        request(
            server,
            "POST",
            "/api/spectrum",
            {"leaf": fit["leaf"], "wavelengths": res["wavelength_nm"]},
        )[2]
    )["results"][0]
    assert spec["reflectance"] == pytest.approx(res["reflectance"], abs=1e-6)
    assert spec["transmittance"] == pytest.approx(res["transmittance"], abs=1e-6)


def test_the_default_fit_wavelengths_are_the_models_grid_thinned(server):
    fit = _fit(server, {"measured": "soybean", "preset": "soybean-1997"})
    w = fit["results"][0]["wavelength_nm"]
    assert (w[0], w[-1], w[1] - w[0], len(w)) == (400.0, 700.0, 2.0, 151)
    assert fit["free"] == ["chlorophyll_ug_cm2", "carotenoids_ug_cm2"]
    assert 30 < fit["values"]["chlorophyll_ug_cm2"] < 60
    leaf = phyllo.Leaf.preset("soybean-0219")
    m = json.loads(request(server, "GET", "/api/measured/soybean")[2])
    w = _invert.fit_wavelengths(
        measured_spectrum(m["wavelength_nm"], m["reflectance"]), leaf, None
    )
    assert (w[0], w[-1], w[1] - w[0], len(w)) == (400.0, 2500.0, 10.0, 211)


def _soybean_rows(step=5, hi=700):
    m = serve_measured("soybean")
    keep = [
        i for i, x in enumerate(m["wavelength_nm"]) if x <= hi and (x - 400) % step == 0
    ]
    return {k: [m[k][i] for i in keep] for k in ("wavelength_nm", "reflectance")}


def test_an_uploaded_spectrum_and_csv_file_are_fitted_alike(server):
    """R alone, as arrays and as a CSV file's text: the same fit, the same as
    phyllo.invert's of those arrays; the file's name in the answer is its last
    part only."""
    rows = _soybean_rows()
    body = {"preset": "soybean-1997", "free": ["chlorophyll_ug_cm2", "ob"]}
    arrays = _fit(server, {**body, "spectrum": rows})
    csv = "# R of LOPEX93 soybean\nwavelength_nm,reflectance\n" + "".join(
        f"{w!r},{r!r}\n" for w, r in zip(rows["wavelength_nm"], rows["reflectance"])
    )
    text = _fit(server, {**body, "csv": csv, "filename": "C:\\data\\soy.csv"})
    assert (arrays["name"], text["name"]) == ("spectrum", "soy.csv")
    assert text["values"] == arrays["values"]
    assert text["uncertainty"] == arrays["uncertainty"]
    assert arrays["rms"]["transmittance"] is None
    res = arrays["results"][0]
    assert res["wavelength_nm"] == rows["wavelength_nm"]
    assert res["measured_reflectance"] == rows["reflectance"]
    assert res["measured_transmittance"] is None
    own = phyllo.invert(
        measured_spectrum(rows["wavelength_nm"], rows["reflectance"]),
        start="soybean-1997",
        free=["chlorophyll_ug_cm2", "ob"],
    )
    for k in ("chlorophyll_ug_cm2", "ob"):
        assert arrays["values"][k] == pytest.approx(own.values[k], rel=1e-9)
        assert arrays["uncertainty"][k] > 0


def test_a_fit_of_the_abaxial_side_at_another_incidence(server):
    body = {
        **SOY_FIT,
        "free": ["chlorophyll_ab_ug_cm2", "water_cm"],
        "side": "abaxial",
        "source": "collimated",
        "incidence": 30,
        "wavelengths": "400:2500:100",
    }
    fit = _fit(server, body)
    assert fit["results"][0]["side"] == "abaxial"
    own = phyllo.invert(
        lopex("soybean"),
        start="soybean-0219",
        free=body["free"],
        side="abaxial",
        source="collimated",
        incidence_deg=30,
        wavelengths_nm=fit["results"][0]["wavelength_nm"],
    )
    assert fit["values"]["water_cm"] == pytest.approx(own.values["water_cm"], rel=1e-9)


def _core(fn):
    return lambda: core_message(fn)


@pytest.mark.parametrize(
    "body, expected",
    [
        (
            {"preset": "soybean-0219"},
            (
                'invalid request: give the measured spectrum as exactly one of "measured" '
                '(a shipped spectrum\'s id), "spectrum" (an object of arrays wavelength_nm, '
                'reflectance and/or transmittance) and "csv" (a measured CSV file\'s text)'
            ),
        ),
        (
            {**SOY_FIT, "csv": "wavelength_nm,reflectance\n500,0.1\n"},
            (
                'invalid request: give the measured spectrum as exactly one of "measured" '
                '(a shipped spectrum\'s id), "spectrum" (an object of arrays wavelength_nm, '
                'reflectance and/or transmittance) and "csv" (a measured CSV file\'s text)'
            ),
        ),
        (
            {"measured": "soybean"},
            (
                'invalid request: give the leaf as exactly one of "preset" (a name) and '
                '"leaf" (an object of leaf-file keys with "model")'
            ),
        ),
        (
            {**SOY_FIT, "measured": "oak"},
            (
                'unknown measured spectrum: "oak" (allowed: 0141-0142, lettuce, soybean, '
                "tomato, walnut)"
            ),
        ),
        (
            {**SOY_FIT, "measured": 5},
            "invalid measured: 5 (allowed: a shipped spectrum's id, GET /api/measured)",
        ),
        (
            {**SOY_FIT, "filename": "a.csv"},
            'invalid filename: "a.csv" (allowed: only with "csv")',
        ),
        (
            {**SOY_FIT, "estimator": "analog"},
            (
                'invalid request key: "estimator" (allowed: measured, spectrum, csv, '
                "filename, leaf, preset, free, wavelengths, side, source, incidence)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": [0.1, 0.2]},
            (
                "invalid spectrum: [0.1, 0.2] (allowed: an object of arrays wavelength_nm, "
                "reflectance, transmittance, weight)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": {"wavelength_nm": [500], "r": [1]}},
            (
                'invalid spectrum: unknown key "r" (allowed: wavelength_nm, reflectance, '
                "transmittance, weight)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": {"reflectance": [0.1]}},
            (
                "invalid spectrum: no wavelength_nm (allowed: an object of arrays "
                "wavelength_nm and reflectance and/or transmittance)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": {"wavelength_nm": [500, 600]}},
            _core(lambda: measured_spectrum([500, 600], name="spectrum")),
        ),
        (
            {
                "preset": "soybean-0219",
                "spectrum": {"wavelength_nm": [500, 600], "reflectance": [0.1, 1.5]},
            },
            "invalid reflectance: 1.5 at 600 nm (allowed: a fraction in [0, 1])",
        ),
        (
            {
                "preset": "soybean-0219",
                "spectrum": {"wavelength_nm": [600, 500], "transmittance": [0.1, 0.2]},
            },
            "invalid wavelength_nm: 500 after 600 (allowed: increasing wavelengths)",
        ),
        (
            {
                "preset": "soybean-0219",
                "spectrum": {"wavelength_nm": [500, 600], "reflectance": ["a", 0.1]},
            },
            "invalid reflectance: not numbers (allowed: numbers)",
        ),
        (
            {
                "preset": "soybean-1997",
                "spectrum": {"wavelength_nm": [300, 350], "reflectance": [0.1, 0.1]},
            },
            (
                "invalid wavelengths: none of the measured 300-350 nm lies in 400-700 nm, "
                'the abm97 model\'s grid (allowed: name them in "wavelengths")'
            ),
        ),
        (
            {
                "preset": "soybean-0219",
                "csv": "wavelength_nm,ref\n500,0.1\n",
                "filename": "/home/me/leaf.csv",
            },
            _core(lambda: parse_measured("wavelength_nm,ref\n500,0.1\n", "leaf.csv")),
        ),
        (
            {"preset": "soybean-0219", "csv": "wavelength_nm,reflectance\n500,x\n"},
            'invalid reflectance: "x" on line 2 of upload (allowed: a number)',
        ),
        (
            {"preset": "soybean-0219", "csv": ["a"]},
            'invalid csv: ["a"] (allowed: the text of a measured CSV file)',
        ),
        (
            {**SOY_FIT, "free": ["chlorophyll_ug_cm2"]},
            _core(
                lambda: phyllo.invert(
                    "lopex:soybean", model="abmb", free=["chlorophyll_ug_cm2"]
                )
            ),
        ),
        (
            {**SOY_FIT, "free": []},
            _core(lambda: phyllo.invert("lopex:soybean", model="abmb", free=[])),
        ),
        (
            {**SOY_FIT, "free": [1, 2]},
            "invalid free: [1, 2] (allowed: a list of the fit's parameter keys)",
        ),
        (
            {**SOY_FIT, "free": "structure"},
            (
                "invalid free: 8 parameters (allowed: at most 6 a fit in phyllo serve; "
                "phyllo invert has no such bound)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": "400:2500:1"},
            (
                'invalid wavelengths: "400:2500:1" (allowed: at most 211 wavelengths a fit '
                "in phyllo serve; 2101 asked)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": list(range(400, 700))},
            (
                "invalid wavelengths: [400, 401, 402, 403, 404, 405, 406, 407, 408, 409, 410, "
                "411, 412, 413, 414, 4... (allowed: at most 211 wavelengths a fit in phyllo serve; "
                "300 asked)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": "400:700:x"},
            (
                'invalid wavelengths: "400:700:x" (allowed: START:END:STEP in nm, end '
                "included, a list 450,550, a number or a list of numbers)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": [400.5, 500]},
            (
                "invalid wavelengths_nm: 400.5 (allowed: wavelengths of the measured "
                "spectrum LOPEX93 soybean 0116, 400-2500 nm)"
            ),
        ),
        (
            {**SOY_FIT, "side": "both"},
            (
                "invalid side: both (measured LOPEX93 soybean 0116 has only the "
                "adaxial face; allowed: adaxial)"
            ),
        ),
        (
            {**SOY_FIT, "side": "up"},
            "invalid side: 'up' (allowed: adaxial, abaxial, both)",
        ),
        (
            {**SOY_FIT, "side": 5},
            "invalid side: 5 (allowed: adaxial, abaxial, both)",
        ),
        (
            {**SOY_FIT, "source": "laser"},
            'invalid source: "laser" (allowed: disk or collimated)',
        ),
        (
            {**SOY_FIT, "incidence": 90},
            "invalid incidence_deg: 90 (allowed: a finite number >= 0 and < 90)",
        ),
        (
            {**SOY_FIT, "incidence": "8"},
            'invalid incidence: "8" (allowed: degrees, a number)',
        ),
        (
            {"measured": "soybean", "leaf": {"model": "abmb", "thickness_m": -1}},
            _core(lambda: phyllo.Leaf(model="abmb", thickness_m=-1)),
        ),
    ],
)
def test_bad_fit_input_is_400_naming_the_field(server, body, expected):
    message = expected() if callable(expected) else expected
    assert error_of(server, "POST", "/api/invert", body) == (400, message)


def test_no_fit_input_is_a_500(server):
    """Odd values in every key: each answer is 200 or 400 with one line."""
    odd = [None, True, -1, 0, 1e308, "", "x", [], [None], {}, {"a": 1}, "NaN", 2**70]
    base = {**SOY_FIT, "free": ["water_cm"], "wavelengths": "400:2500:200"}
    for key in ("measured", "spectrum", "csv", "free", "wavelengths", "side"):
        for v in odd:
            body = {**base, key: v}
            if key in ("spectrum", "csv"):
                del body["measured"]
            status, _, data = request(server, "POST", "/api/invert", body)
            assert status in (200, 400), (key, v, status, data)
            if status == 400:
                message = json.loads(data)["error"]
                assert message and "\n" not in message
    for key in ("source", "incidence", "filename", "preset"):
        for v in odd:
            status, _, data = request(server, "POST", "/api/invert", {**base, key: v})
            assert status in (200, 400), (key, v, status, data)


def test_a_fit_body_over_the_bound_is_413(server):
    from phyllo.serve._guard import MAX_BODY_BYTES

    csv = "wavelength_nm,reflectance\n" + "500,0.1\n" * (MAX_BODY_BYTES // 8)
    body = json.dumps({"preset": "soybean-0219", "csv": csv}).encode()
    status, message = error_of(
        server,
        "POST",
        "/api/invert",
        raw=body,
        headers={"content-type": "application/json"},
    )
    assert (status, message) == (
        413,
        (
            f"invalid request body: {len(body)} bytes (allowed: at most {MAX_BODY_BYTES} "
            "bytes)"
        ),
    )
    assert (
        request(server, "POST", "/api/invert", {**SOY_FIT, "free": ["water_cm"]})[0]
        == 200
    )


def test_a_fit_is_bounded_in_time(monkeypatch):
    """ABM-U (no depth table) at 211 wavelengths takes seconds: past the bound the
    worker is killed and replaced, and the next fit runs."""
    monkeypatch.setattr(_invert, "FIT_SECONDS", 0.5)
    app = create_app()
    slow = json.dumps({"measured": "0141-0142", "preset": "corn-0141"}).encode()
    try:
        t0 = time.monotonic()
        status, data = anyio.run(_asgi, app, "POST", "/api/invert", slow)
        assert time.monotonic() - t0 < 10
        assert (status, json.loads(data)["error"]) == (
            400,
            (
                "invert: the fit ran past 0.5 s, the bound of phyllo serve (free lobe "
                "exponents, ABM-U and many wavelengths make it slow; phyllo invert has no "
                "bound)"
            ),
        )
        assert app.explorer.solver.replaced == 1
        assert app.explorer.fits == 0
    finally:
        app.explorer.solver.close()


def test_a_fit_stops_when_its_client_goes_away(server):
    """The page's Stop button drops the request: the worker is killed, the fit no
    longer counts, and the next fit runs."""
    before = json.loads(request(server, "GET", "/api/status")[2])["solver"]["replaced"]
    status = _post_and_leave(
        server, "/api/invert", {"measured": "0141-0142", "preset": "corn-0141"}, before
    )
    assert status["solver"]["replaced"] == before + 1 and status["fits"] == 0
    assert (
        request(server, "POST", "/api/invert", {**SOY_FIT, "free": ["water_cm"]})[0]
        == 200
    )


def test_too_many_fits_at_once_are_429(monkeypatch):
    monkeypatch.setattr(_invert, "MAX_FITS", 0)
    body = json.dumps(SOY_FIT).encode()
    status, data = anyio.run(_asgi, create_app(), "POST", "/api/invert", body)
    assert (status, json.loads(data)["error"]) == (
        429,
        "too many fits running (allowed: 0 at once): try again when one has ended",
    )


def test_a_fit_without_scipy_is_501(monkeypatch):
    monkeypatch.setattr(_invert.importlib.util, "find_spec", lambda name, *a: None)
    app = create_app()
    info = anyio.run(_asgi, app, "GET", "/api/invert")
    assert json.loads(info[1])["unavailable"] == _invert.unavailable()
    body = json.dumps(SOY_FIT).encode()
    status, data = anyio.run(_asgi, app, "POST", "/api/invert", body)
    assert (status, json.loads(data)["error"]) == (
        501,
        (
            "invert: phyllo.invert needs scipy, which this installation lacks (pip install "
            "'phyllo[invert]')"
        ),
    )


def test_a_worker_past_its_memory_bound_is_replaced_after_its_answer(monkeypatch):
    monkeypatch.setattr(_solver, "RETIRE_MIB", 0)
    app = create_app()
    ok = json.dumps({"preset": "soybean-1997"}).encode()
    try:
        for n in (1, 2):
            assert anyio.run(_asgi, app, "POST", "/api/spectrum", ok)[0] == 200
            assert app.explorer.solver.replaced == n
    finally:
        app.explorer.solver.close()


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
