"""The leaf explorer in a real browser: headless Chromium (Debian's, through
playwright-core from tools/explorer; no browser download) drives the page served by
``phyllo serve`` on 127.0.0.1 (tools/explorer/test/browser.mjs) and reports what it
saw; these tests check it. A moved slider redraws the curves, every control does
what it says, a fit fills its table and moves the sliders, the screenshots have
curves in them, the console stays clean.

Skipped, saying why, without Chromium (``apt-get install chromium``), Node.js or
``tools/explorer/node_modules`` (``npm ci --prefix tools/explorer``). With
``PHYLLO_EXPLORER_SCREENSHOT=PATH`` the screenshot after the fit is also copied to
PATH (the README's is docs/img/explorer.png).
"""

from __future__ import annotations

import http.client
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import phyllo
from phyllo.serve._invert import invert_request
from phyllo.serve._measured import measured
from phyllo.serve._spectrum import spectrum_text
from phyllo.serve.loadtest import ServerProcess

ROOT = Path(__file__).resolve().parents[2]
EXPLORER = ROOT / "tools" / "explorer"
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
SAMPLE_JSON = ROOT / "crates/phyllo-core/data/npsg/samples/lopex_0141_0142.json"
#: The curves' colours (tools/explorer/src/spectra.js).
REFLECTANCE_RGB = (0x1A, 0x7F, 0x37)
TRANSMITTANCE_RGB = (0x1F, 0x5F, 0xBF)
GOOD_TOML = """\
model = "abm97"
eta_c = 1.6
ob = 5.0
eta_m = 1.41
chlorophyll_ug_cm2 = 25.0
mesophyll_thickness_cm = 0.0072
eta_a = 1.42
"""


BAD_TOML = 'model = "abm97"\neta_c = \n'


def _measured_csv() -> str:
    """LOPEX93 tomato's R and T every 10 nm as a measured CSV file, the fit panel's
    upload."""
    m = measured("tomato")
    rows = zip(m["wavelength_nm"], m["reflectance"], m["transmittance"])
    lines = [f"{w:g},{r:g},{t:g}" for i, (w, r, t) in enumerate(rows) if i % 10 == 0]
    return (
        "# LOPEX93 tomato, every 10 nm\nwavelength_nm,reflectance,transmittance\n"
        + "\n".join(lines)
        + "\n"
    )


#: The leaf of the two-face file the fit panel uploads, and its wavelengths.
TWO_FACE_CHANGES = {"palisade_pigment_fraction": 0.55, "palisade_water_fraction": 0.8}
TWO_FACE_NM = np.arange(400.0, 2401.0, 20.0)


def _two_face_csv() -> str:
    """Both faces of a dorsiventral leaf, exact, as ``phyllo spectrum --side both``
    writes them (a ``side`` column): the fit panel's two-face upload."""
    leaf = phyllo.Leaf.preset("soybean-0219-dorsiventral").replace(**TWO_FACE_CHANGES)
    s = phyllo.spectrum(
        leaf, side="both", wavelengths_nm=TWO_FACE_NM, estimator="exact"
    )
    return s.to_csv()


def _missing() -> str | None:
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        return f"no Chromium at {CHROMIUM} (apt-get install chromium)"
    if shutil.which("node") is None:
        return "no Node.js (node) on PATH"
    if not (EXPLORER / "node_modules" / "playwright-core").is_dir():
        return "no tools/explorer/node_modules/playwright-core (npm ci --prefix tools/explorer)"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=str(_missing()))


#: How long the server may take to cancel the runs of a page that has closed.
GONE_S = 5.0


@pytest.fixture(scope="module")
def seen(tmp_path_factory):
    """What the browser saw: the driver's report, its screenshot and downloads."""
    out = tmp_path_factory.mktemp("browser-out")
    files = tmp_path_factory.mktemp("browser-files")
    (files / "good.toml").write_text(GOOD_TOML)
    (files / "bad.toml").write_text(BAD_TOML)
    shutil.copy(SAMPLE_JSON, files / "sample.json")
    (files / "measured.csv").write_text(_measured_csv())
    (files / "two_faces.csv").write_text(_two_face_csv())
    with ServerProcess() as server:
        r = subprocess.run(
            ["node", "test/browser.mjs", server.url + "/", str(out), str(files)],
            cwd=EXPLORER,
            capture_output=True,
            text=True,
            timeout=240,
            check=False,
            env={**os.environ, "CHROMIUM": CHROMIUM},
        )
        # The page's last run (its rays may still be running when the browser
        # closes) is cancelled once the server sees its client gone: wait for that,
        # a few seconds at most, then take the server's record of the runs.
        t0 = time.monotonic()
        while True:
            conn = http.client.HTTPConnection(*server.address, timeout=30)
            conn.request("GET", "/api/gonio", headers={"host": "127.0.0.1"})
            gonio_runs = json.loads(conn.getresponse().read())
            conn.close()
            if not gonio_runs["running"] or time.monotonic() - t0 > GONE_S:
                break
            time.sleep(0.05)
    assert r.returncode == 0, r.stderr[-4000:]
    report = json.loads(r.stdout)
    failed = {k: v["failed"] for k, v in report["steps"].items() if "failed" in v}
    assert failed == {}, failed
    target = os.environ.get("PHYLLO_EXPLORER_SCREENSHOT")
    if target:
        shutil.copy(out / "fit.png", target)
    report["out"] = out
    report["gonio_runs"] = gonio_runs
    return report


def _changed(step):
    return step["before"] != step["after"]


def test_a_moved_slider_redraws_the_curves(seen):
    s = seen["steps"]["slider"]
    assert _changed(s)
    assert float(s["valueAfter"]) > float(s["valueBefore"])


def test_every_input_reached_a_redrawn_curve(seen):
    lat = seen["steps"]["latency_abm97"]["latencies"]
    assert len(lat) == 40 and all(x > 0 for x in lat)
    drag = seen["steps"]["latency_drag_abm97"]["latencies"]
    assert len(drag) == 50
    abmb = seen["steps"]["model_abmb"]["latencies"]
    print(
        "input to redrawn curve, ms: abm97 one at a time p50 "
        f"{np.median(lat):.1f} p90 {np.percentile(lat, 90):.1f}; dragged (50/s) p50 "
        f"{np.median(drag):.1f} p90 {np.percentile(drag, 90):.1f}; abmb p50 "
        f"{np.median(abmb):.1f}"
    )


def test_bad_values_are_shown_next_to_their_fields(seen):
    s = seen["steps"]
    leaf = phyllo.Leaf.preset("soybean-1997")
    with pytest.raises(ValueError) as e:
        leaf.replace(chlorophyll_ug_cm2=400)
    assert s["number_field_error"]["shown"] == str(e.value)
    assert s["number_field_error"]["invalid"] == "true"
    assert s["number_field_error"]["cleared"] == "" and _changed(
        s["number_field_error"]
    )
    with pytest.raises(ValueError) as e:
        phyllo.spectrum(leaf, incidence_deg=90, estimator="exact")
    assert s["incidence_error"]["shown"] == str(e.value)
    assert s["incidence_error"]["cleared"] == ""
    with pytest.raises(ValueError) as e:
        spectrum_text(s["wavelengths"]["badBody"])
    assert s["wavelengths"]["shown"] == str(e.value)
    with pytest.raises(ValueError) as e:
        phyllo.Leaf.from_toml(BAD_TOML, "bad.toml")
    assert s["upload"]["bad"] == str(e.value)
    assert s["gonio_controls"]["error"].startswith("invalid wavelength_nm: 3000")
    assert s["gonio_controls"]["errorCleared"] == ""


def test_every_control_changes_what_is_drawn(seen):
    s = seen["steps"]
    for name in (
        "choice",
        "source",
        "incidence_slider",
        "measured",
        "legend",
        "preset",
    ):
        assert _changed(s[name]), name
    assert float(s["incidence_slider"]["value"]) > 8
    assert s["wavelengths"]["wavelengths"] == 21 and s["wavelengths"]["restored"] == 61
    assert s["model_abmb"]["wavelengths"] == 421 and s["model_abmb"]["sieve"] is True
    assert _changed(s["model_abmb"]) and _changed(s["model_abmb"]["sieveToggled"])
    assert s["model_abmb"]["params"] == 13
    assert s["preset"]["model"] == "abmu"
    up = s["upload"]
    assert _changed(up["good"]) and up["goodSource"] == "from good.toml"
    assert (up["goodModel"], up["goodChlorophyll"]) == ("abm97", "25")
    assert _changed(up["sample"]) and up["sampleSource"] == "from sample.json"
    assert up["sampleError"] == ""


def test_the_rms_shown_is_the_models_difference_from_the_measured_spectrum(seen):
    step = seen["steps"]["measured"]
    body = step["body"]
    spec = json.loads(spectrum_text(body)[0])
    ad = next(r for r in spec["results"] if r["side"] == "adaxial")
    m = measured("soybean")
    w = np.array(ad["wavelength_nm"])
    r = np.interp(w, m["wavelength_nm"], m["reflectance"])
    t = np.interp(w, m["wavelength_nm"], m["transmittance"])
    rms_r = np.sqrt(np.mean((np.array(ad["reflectance"]) - r) ** 2))
    rms_t = np.sqrt(np.mean((np.array(ad["transmittance"]) - t) ** 2))
    assert step["rms"]["n"] == len(w)
    assert step["rms"]["reflectance"] == pytest.approx(rms_r, rel=1e-9)
    assert step["rms"]["transmittance"] == pytest.approx(rms_t, rel=1e-9)
    assert f"R {rms_r:.4f}, T {rms_t:.4f}" in step["rmsText"]
    assert "LOPEX sample 0116" in step["source"]


def test_the_downloads_are_the_command_lines_files(seen):
    step = seen["steps"]["downloads"]
    out = seen["out"]
    assert (step["csvName"], step["tomlName"]) == ("spectrum.csv", "leaf.toml")
    body = step["body"]
    assert (out / "spectrum.csv").read_text() == spectrum_text(
        {**body, "format": "csv"}
    )[0]
    cli = Path(sys.executable).parent / "phyllo"
    args = [
        str(cli if cli.exists() else "phyllo"),
        "spectrum",
        "--leaf",
        str(out / "leaf.toml"),
    ]
    args += [
        "--side",
        "both",
        "--source",
        body["source"],
        "--incidence",
        str(body["incidence"]),
    ]
    args += ["--estimator", "exact", "--format", "json"]
    text = subprocess.run(args, capture_output=True, text=True, check=True).stdout
    assert text == spectrum_text(body)[0]


def test_the_gonio_view_runs_stops_and_follows_its_controls(seen):
    g = seen["steps"]["gonio_controls"]
    first = seen["steps"]["gonio_first"]
    assert first["status"].startswith("1,000,000 rays in ") and first["progress"] == 1
    assert g["wavelength"].startswith("1,000,000 rays in ")
    assert g["side"].startswith("1,000,000 rays in ") and g["sideChanged"]
    assert g["stopped"] == "stopped"
    assert g["afterInput"] == "waiting for the inputs to rest..."
    assert g["off"] == "off"
    assert g["on"].startswith("1,000,000 rays in ")
    # On the server: the stopped run and the one dropped by the input both ended
    # short of their rays, and nothing runs on once the page has closed.
    runs = seen["gonio_runs"]
    cut = [r for r in runs["recent"] if r["status"] == "cancelled"]
    assert runs["running"] == [] and len(cut) >= 2
    assert all(r["rays"] < r["rays_requested"] for r in cut)


def _shown(answer, key):
    """The table's value and sd texts of ``key`` for ``answer``: the sd to its
    second significant digit, the value to the same decimals (fit.js's withSd)."""
    v, sd = answer["values"][key], answer["uncertainty"][key]
    d = min(12, max(0, 1 - int(np.floor(np.log10(sd)))))
    return f"{v:.{d}f}", f"± {sd:.{d}f}"


def _same_fit(step):
    """The fit the page showed is the server's for the body it sent, as
    phyllo.invert computes it here."""
    here = invert_request(step["body"])
    answer = step["answer"]
    assert answer["free"] == here["free"]
    for k in here["free"]:
        assert answer["values"][k] == pytest.approx(here["values"][k], rel=1e-9), k
    return answer


def test_a_fit_fills_its_table_and_moves_the_sliders(seen):
    s = seen["steps"]["fit_lopex"]
    assert s["error"] == "" and s["busySeen"] and not s["busyAfter"]
    assert s["button"] == "Fit"
    # The checkboxes are the model's fit table, its default free set ticked.
    from phyllo.invert import DEFAULT_FREE, parameters

    assert s["free"] == [
        [p.key, p.key in DEFAULT_FREE["abm97"]] for p in parameters("abm97")
    ]
    assert s["body"]["free"] == ["chlorophyll_ug_cm2", "carotenoids_ug_cm2", "ob"]
    assert s["body"]["measured"] == "soybean"
    answer = _same_fit(s)
    units = {p.key: p.unit for p in parameters("abm97")}
    assert [r[0] for r in s["rows"]] == answer["free"]
    for key, value, sd, unit in s["rows"]:
        assert (value, sd) == _shown(answer, key), key
        assert unit.startswith("" if units[key] == "-" else units[key])
    n = len(answer["results"][0]["wavelength_nm"])
    r, t = answer["rms"]["reflectance"], answer["rms"]["transmittance"]
    assert s["rms"] == f"RMS, adaxial, {n} wavelengths: R {r:.4f}, T {t:.4f}"
    assert s["note"].startswith("converged; ")
    # The fitted leaf is on the sliders, the curves redrawn from it, and the
    # measured spectrum fitted is on top.
    assert (
        float(s["after"]) == answer["leaf"]["chlorophyll_ug_cm2"] != float(s["before"])
    )
    assert float(s["ob"]) == answer["leaf"]["ob"]
    assert s["leaf"] == answer["leaf"] and s["redrawn"]
    assert s["measured"] == "soybean" and s["measuredRms"].startswith("RMS difference")
    assert s["leafSource"] == "fitted to LOPEX93 soybean 0116"


def test_the_fitted_leaf_can_be_undone_and_applied_again(seen):
    s = seen["steps"]["fit_toggle"]
    before = seen["steps"]["fit_lopex"]["before"]
    after = seen["steps"]["fit_lopex"]["after"]
    assert (s["restored"], s["label"]) == (before, "Apply the fitted leaf")
    assert (s["again"], s["labelAgain"]) == (after, "Back to the start leaf")


def test_a_refused_fit_is_shown_next_to_the_panel(seen):
    from phyllo.invert import parameters

    s = seen["steps"]["fit_error"]
    keys = ", ".join(p.key for p in parameters("abm97"))
    assert s["error"] == (
        f"invalid free: no free parameters (allowed: one or more of {keys})"
    )
    assert s["rowsKept"] == 3


def test_a_fit_to_an_uploaded_csv_file_draws_it_on_top(seen):
    s = seen["steps"]["fit_upload"]
    assert s["fileShown"] and s["error"] == "" and s["busySeen"]
    assert s["free"] == [
        "chlorophyll_ab_ug_cm2",
        "carotenoids_ug_cm2",
        "water_cm",
        "dry_matter_g_cm2",
    ]
    body = s["body"]
    assert (body["filename"], body["csv"]) == ("measured.csv", _measured_csv())
    answer = _same_fit(s)
    assert answer["name"] == "measured.csv"
    assert len(answer["results"][0]["wavelength_nm"]) == 211
    for key, value, sd, _ in s["rows"]:
        assert (value, sd) == _shown(answer, key), key
    assert float(s["after"]) == pytest.approx(
        answer["leaf"]["chlorophyll_a_g_cm3"], rel=1e-12
    )
    assert float(s["after"]) != float(s["before"])
    assert (s["measured"], s["option"]) == ("upload:", "measured.csv (uploaded)")
    assert s["source"] == "uploaded, at the fit's 211 wavelengths"
    assert s["measuredRms"].startswith("RMS difference, adaxial, 421 wavelengths: R ")
    assert s["leafSource"] == "fitted to measured.csv"


def _count(img, rgb, tol=40):
    d = np.abs(img[..., :3] - np.array(rgb, dtype=float)).max(axis=-1)
    return int((d <= tol).sum())


def test_the_screenshot_has_curves_drawn(seen):
    import matplotlib.image as mpimg

    step = seen["steps"]["screenshot"]
    img = mpimg.imread(step["path"])[..., :3] * 255.0
    for box, least in ((step["spectra"], 1500), (step["gonio"], 800)):
        x0, y0 = int(box["x"]), int(box["y"])
        crop = img[y0 : y0 + int(box["height"]), x0 : x0 + int(box["width"])]
        assert _count(crop, REFLECTANCE_RGB) > least
        assert _count(crop, TRANSMITTANCE_RGB) > least
    spectra = step["spectra"]
    x0, y0 = int(spectra["x"]), int(spectra["y"])
    crop = img[y0 : y0 + int(spectra["height"]), x0 : x0 + int(spectra["width"])]
    assert _count(crop, (0x22, 0x22, 0x22), tol=30) > 300  # the measured curves
    assert "RMS difference, adaxial, 61 wavelengths" in step["rmsText"]


def test_the_fit_screenshot_has_the_fitted_curves_and_the_measured_on_top(seen):
    import matplotlib.image as mpimg

    step = seen["steps"]["fit_upload"]
    img = mpimg.imread(step["path"])[..., :3] * 255.0
    box = step["spectra"]
    x0, y0 = int(box["x"]), int(box["y"])
    crop = img[y0 : y0 + int(box["height"]), x0 : x0 + int(box["width"])]
    assert _count(crop, REFLECTANCE_RGB) > 1500
    assert _count(crop, TRANSMITTANCE_RGB) > 1500
    assert _count(crop, (0x22, 0x22, 0x22), tol=30) > 300


def test_the_console_has_no_errors_but_the_refusals_asked_for(seen):
    assert seen["pageErrors"] == []
    errors = [c for c in seen["console"] if c["type"] == "error"]
    refusals = [
        c
        for c in errors
        if c["text"]
        == "Failed to load resource: the server responded with a status of 400 (Bad Request)"
    ]
    assert refusals == errors
    assert len(refusals) == seen["deliberate400"]
    warnings = [
        c
        for c in seen["console"]
        if c["type"] == "warning" and "willReadFrequently" not in c["text"]
    ]
    assert warnings == []


def test_a_two_face_file_is_fitted_as_one_leaf_and_both_faces_drawn(seen):
    s = seen["steps"]["fit_two_faces"]
    assert s["error"] == "" and "side" not in s["body"]
    assert s["body"]["filename"] == "two_faces.csv"
    answer = _same_fit(s)
    assert [r["side"] for r in answer["results"]] == ["adaxial", "abaxial"]
    n = len(TWO_FACE_NM)
    shown = [
        f"{side}, {n} wavelengths: R {q['reflectance']:.4f}, T {q['transmittance']:.4f}"
        for side, q in answer["rms_sides"].items()
    ]
    assert s["rms"] == "RMS, " + "; ".join(shown)
    # The file's own leaf, recovered from the preset's start.
    for key, value in TWO_FACE_CHANGES.items():
        assert answer["leaf"][key] == pytest.approx(value, rel=0.01), key
    # Both measured faces drawn, each with its RMS difference from the model's.
    assert s["measuredRms"].startswith("RMS difference, adaxial, ")
    assert "; abaxial, " in s["measuredRms"]
    assert s["leafSource"] == "fitted to two_faces.csv"
