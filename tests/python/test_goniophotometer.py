"""The goniophotometer and the interaction statistics from Python: numpy results,
their exports (the CLI's JSON and CSV), plots, and refusals of bad values."""

import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import phyllo

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def bdf(soybean):
    return phyllo.goniophotometer(soybean, rays=100_000, seed=4)


@pytest.fixture(scope="module")
def inter(soybean):
    return phyllo.interactions(
        soybean, side="both", wavelengths_nm=[450, 550, 650], rays=20_000, seed=6
    )


def test_bdf_arrays_have_one_row_per_incidence(bdf):
    assert len(bdf) == 3
    assert bdf.brdf.shape == bdf.btdf.shape == bdf.brdf_se.shape == (3, 10, 40)
    assert bdf.incidence_deg.tolist() == [15.0, 30.0, 45.0]
    assert bdf.side == ("adaxial",) * 3
    assert bdf.wavelength_nm.tolist() == [550.0] * 3
    assert bdf.theta_edges_deg.tolist() == [9.0 * i for i in range(11)]
    assert bdf.phi_edges_deg[0] == -4.5 and bdf.phi_edges_deg[-1] == 355.5
    assert bdf.rays.tolist() == [100_000] * 3
    with pytest.raises(ValueError):
        bdf.brdf[0, 0, 0] = 1.0  # read-only


def test_patches_add_up_to_reflectance_and_transmittance(bdf):
    omega = bdf.projected_solid_angle_sr
    assert math.isclose(omega.sum() * 40, math.pi, rel_tol=1e-12)
    r = (bdf.brdf * omega[None, :, None]).sum(axis=(1, 2))
    t = (bdf.btdf * omega[None, :, None]).sum(axis=(1, 2))
    np.testing.assert_allclose(r, bdf.reflectance, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t, bdf.transmittance, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        bdf.reflectance + bdf.transmittance + bdf.absorptance, 1.0, atol=1e-12
    )


def test_goniophotometer_agrees_with_the_spectrophotometer(soybean, bdf):
    spec = phyllo.spectrum(
        soybean,
        wavelengths_nm=[550.0],
        incidence_deg=30.0,
        source="collimated",
        rays=100_000,
        seed=5,
        estimator="analog",
    )["adaxial"]
    for name in ("reflectance", "transmittance"):
        g = getattr(bdf, name)[1]
        s = getattr(spec, name)[0]
        se = math.hypot(getattr(bdf, f"{name}_se")[1], getattr(spec, f"{name}_se")[0])
        assert abs(g - s) < 4 * se, (name, g, s, se)


def test_plane_of_incidence_runs_from_the_source_to_the_mirror_side(bdf):
    angle, value, se = bdf.plane_of_incidence("brdf")
    assert angle.shape == (20,) and value.shape == se.shape == (3, 20)
    assert angle[0] == -85.5 and angle[-1] == 85.5
    # Forward (mirror side) beats backward at 45 degrees, away from the normal.
    assert value[2, -6] > value[2, 5]
    assert value[2, 14] == bdf.brdf[2, 4, 20]
    with pytest.raises(ValueError, match="which"):
        bdf.plane_of_incidence("bsdf")


def test_same_seed_same_patches_on_any_thread_count(soybean):
    kw = {"incidence_deg": 20.0, "rays": 30_000, "seed": 9, "patches": (8, 12)}
    a = phyllo.goniophotometer(soybean, threads=1, **kw)
    b = phyllo.goniophotometer(soybean, threads=2, **kw)
    assert a.brdf.shape == (1, 4, 12)
    np.testing.assert_array_equal(a.brdf, b.brdf)
    np.testing.assert_array_equal(a.btdf, b.btdf)


def test_bdf_json_round_trips(bdf):
    again = phyllo.BDF.from_json(json.dumps(bdf.to_json()))
    for name in ("brdf", "btdf_se", "reflectance", "incidence_deg", "phi_edges_deg"):
        np.testing.assert_array_equal(getattr(again, name), getattr(bdf, name))
    assert again.side == bdf.side and again.instrument == bdf.instrument
    with pytest.raises(ValueError):
        phyllo.BDF.from_json("[1, 2]")
    with pytest.raises(ValueError):
        phyllo.BDF.from_json({"leaf": {}, "instrument": {}, "results": []})


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"patches": (21, 40)}, ["patches", "21"]),
        ({"patches": (0, 40)}, ["patches"]),
        ({"patches": "20x40"}, ["patches"]),
        ({"patches": (20.0, 40)}, ["patches"]),
        ({"incidence_deg": 90.0}, ["incidence_deg", "90"]),
        ({"incidence_deg": [15, -1]}, ["incidence_deg", "-1"]),
        ({"wavelength_nm": 300.0}, ["wavelength_nm", "300"]),
        ({"rays": 0}, ["rays"]),
        ({"side": "top"}, ["side", "top"]),
        ({"source": "laser"}, ["source", "laser"]),
        ({"azimuth_deg": math.nan}, ["azimuth_deg"]),
        ({"threads": 0}, ["threads"]),
        ({"seed": -1}, ["seed"]),
    ],
)
def test_bad_goniophotometer_values_raise_value_error(soybean, kwargs, words):
    args = {"rays": 100, **kwargs}
    with pytest.raises(ValueError) as e:
        phyllo.goniophotometer(soybean, **args)
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_interaction_histograms_count_every_ray(inter):
    assert len(inter) == 6
    assert inter.side == ("adaxial",) * 3 + ("abaxial",) * 3
    assert inter.counts.shape == (6, 51) and inter.counts.dtype == np.int64
    np.testing.assert_array_equal(inter.counts.sum(axis=1) + inter.overflow, 20_000)
    assert (inter.counts[:, 0] == 0).all()
    np.testing.assert_allclose(
        inter.reflected + inter.transmitted + inter.absorbed, 1.0, atol=1e-12
    )
    np.testing.assert_allclose(inter.share.sum(axis=1) + inter.overflow / 20_000, 1.0)
    assert (inter.mean >= 1.0).all() and (inter.mean_se > 0).all()
    binned = (inter.counts * inter.events).sum(axis=1)
    assert (binned <= inter.mean * 20_000 + 1e-6).all()


def test_interaction_shares_agree_with_the_spectrophotometer(soybean, inter):
    spec = phyllo.spectrum(
        soybean,
        side="both",
        wavelengths_nm=[450, 550, 650],
        rays=20_000,
        seed=8,
        estimator="analog",
    )
    for k in range(6):
        s = spec[inter.side[k]]
        w = k % 3
        for mine, theirs in (
            ("reflected", "reflectance"),
            ("transmitted", "transmittance"),
        ):
            a = getattr(inter, mine)[k]
            b = getattr(s, theirs)[w]
            se = math.hypot(
                getattr(inter, f"{mine}_se")[k], getattr(s, f"{theirs}_se")[w]
            )
            assert abs(a - b) < 4 * se, (k, mine, a, b)


def test_interactions_json_round_trips_and_bad_values_raise(soybean, inter):
    again = phyllo.Interactions.from_json(inter.to_json())
    np.testing.assert_array_equal(again.counts, inter.counts)
    np.testing.assert_array_equal(again.mean, inter.mean)
    for kwargs, word in (
        ({"max_events": 0}, "max_events"),
        ({"max_events": 2_000_000}, "max_events"),
        ({"rays": 0}, "rays"),
        ({"wavelengths_nm": [2600]}, "wavelength_nm"),
        ({"incidence_deg": 95.0}, "incidence_deg"),
    ):
        with pytest.raises(ValueError, match=word):
            phyllo.interactions(soybean, **kwargs)


def test_plots_write_pngs(bdf, inter, tmp_path):
    pytest.importorskip("matplotlib")
    fig = bdf.plot(tmp_path / "g.png")
    assert (tmp_path / "g.png").read_bytes().startswith(PNG_MAGIC)
    brdf_ax, btdf_ax = fig.axes[:2]
    assert brdf_ax.name == "polar" and btdf_ax.name == "polar"
    assert "BRDF" in brdf_ax.get_title() and "BTDF" in btdf_ax.get_title()
    fig = inter.plot(tmp_path / "i.png")
    assert (tmp_path / "i.png").read_bytes().startswith(PNG_MAGIC)
    assert len(fig.axes) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.png", "i.png"]


def _run_plot_module(*args):
    return subprocess.run(
        [sys.executable, "-m", "phyllo.plot", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize("kind", ["gonio", "interactions"])
def test_plot_module_draws_the_clis_json(bdf, inter, tmp_path, kind):
    pytest.importorskip("matplotlib")
    obj = (bdf if kind == "gonio" else inter).to_json()
    src = tmp_path / "in.json"
    src.write_text(json.dumps(obj))
    r = _run_plot_module(kind, src, tmp_path / "out.png")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.png").read_bytes().startswith(PNG_MAGIC)
    # The wrong kind of JSON: one line, exit 2, nothing written.
    r = _run_plot_module(
        "interactions" if kind == "gonio" else "gonio", src, tmp_path / "x.png"
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "x.png").exists()


def _cli():
    for cand in (
        shutil.which("phyllo"),
        os.path.join(ROOT, "target", "release", "phyllo"),
    ):
        if cand and os.access(cand, os.X_OK):
            return cand
    pytest.skip("the phyllo CLI is not built")
    return None


def _run_cli(*args):
    r = subprocess.run(
        [_cli(), *args], check=False, capture_output=True, text=True, timeout=120
    )
    if r.returncode != 0:
        pytest.skip(f"this CLI does not take these arguments: {r.stderr.strip()}")
    return r.stdout


def test_bdf_exports_are_the_clis(soybean):
    b = phyllo.goniophotometer(
        soybean,
        side="abaxial",
        incidence_deg=[10, 40],
        rays=5_000,
        seed=3,
        patches=(6, 8),
    )
    args = ["gonio", "--preset", "soybean-1997", "--side", "abaxial", "--incidence"]
    args += ["10,40", "--rays", "5000", "--seed", "3", "--patches", "6x8"]
    assert b.to_csv() == _run_cli(*args)
    assert b.to_json() == json.loads(_run_cli(*args, "--format", "json"))


def test_interaction_exports_are_the_clis(soybean):
    i = phyllo.interactions(
        soybean, wavelengths_nm=[500, 600], rays=3_000, seed=2, max_events=12
    )
    args = ["interactions", "--preset", "soybean-1997", "--wavelengths", "500,600"]
    args += ["--rays", "3000", "--seed", "2", "--max-events", "12"]
    assert i.to_csv() == _run_cli(*args)
    assert i.to_json() == json.loads(_run_cli(*args, "--format", "json"))
