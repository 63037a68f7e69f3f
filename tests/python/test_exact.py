"""The exact solver from Python and the CLI (``estimator="exact"``, ``--estimator exact``)."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import phyllo

PHYLLO = pathlib.Path(sys.executable).with_name("phyllo")


def test_exact_agrees_with_the_white_estimator(soybean):
    wl = [450.0, 550.0, 680.0]
    ex = phyllo.spectrum(soybean, side="both", wavelengths_nm=wl, estimator="exact")
    mc = phyllo.spectrum(
        soybean, side="both", wavelengths_nm=wl, rays=1_000_000, seed=3
    )
    for side in ("adaxial", "abaxial"):
        a, b = ex[side], mc[side]
        for x, sx, y, sy in [
            (a.reflectance, a.reflectance_se, b.reflectance, b.reflectance_se),
            (a.transmittance, a.transmittance_se, b.transmittance, b.transmittance_se),
        ]:
            z = (x - y) / np.hypot(sx, sy)
            assert np.all(np.abs(z) < 4), z
        np.testing.assert_allclose(a.absorptance, 1 - a.reflectance - a.transmittance)


def test_exact_reports_its_grid_and_no_rays(soybean):
    s = phyllo.spectrum(soybean, wavelengths_nm=550.0, estimator="exact", grid=32)
    assert s.instrument["estimator"] == "exact"
    assert s.instrument["grid"] == 32
    assert s.instrument["rays"] == 0
    assert s.instrument["tolerance"] is None
    side = s["adaxial"]
    assert np.all(side.rays == 0)
    assert np.all((side.reflectance_se > 0) & (side.reflectance_se < 1e-3))
    # The default grid for abm97 is 24, for abmb 16, for abmu 32.
    assert (
        phyllo.spectrum(soybean, wavelengths_nm=550.0, estimator="exact").instrument[
            "grid"
        ]
        == 24
    )
    corn = phyllo.Leaf.preset("corn-0141")
    c = phyllo.spectrum(corn, wavelengths_nm=[800.0, 1450.0], estimator="exact")
    assert c.instrument["grid"] == 32
    assert np.all(c["adaxial"].reflectance > 0.1)


def test_exact_refuses_rays_and_grids_it_cannot_use(soybean):
    with pytest.raises(ValueError, match="grid"):
        phyllo.spectrum(soybean, wavelengths_nm=550.0, estimator="exact", grid=7)
    with pytest.raises(ValueError, match="grid"):
        phyllo.spectrum(soybean, wavelengths_nm=550.0, estimator="exact", grid=1024)
    with pytest.raises(ValueError, match="grid"):
        phyllo.spectrum(soybean, wavelengths_nm=550.0, rays=100, grid=32)
    with pytest.raises(ValueError, match="rays"):
        phyllo.spectrum(soybean, wavelengths_nm=550.0, estimator="exact", rays=100)
    with pytest.raises(ValueError, match="estimator"):
        phyllo.spectrum(soybean, wavelengths_nm=550.0, estimator="exakt")


def test_cli_and_python_give_the_same_exact_numbers(soybean):
    out = subprocess.run(
        [
            str(PHYLLO),
            "spectrum",
            "--preset",
            "soybean-1997",
            "--side",
            "both",
            "--wavelengths",
            "450,600",
            "--estimator",
            "exact",
            "--format",
            "json",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    cli = phyllo.Spectrum.from_json(json.loads(out))
    py = phyllo.spectrum(
        soybean, side="both", wavelengths_nm=[450, 600], estimator="exact"
    )
    assert cli.instrument["grid"] == py.instrument["grid"] == 24
    for side in ("adaxial", "abaxial"):
        np.testing.assert_array_equal(cli[side].reflectance, py[side].reflectance)
        np.testing.assert_array_equal(
            cli[side].transmittance_se, py[side].transmittance_se
        )
    bad = subprocess.run(
        [str(PHYLLO), "spectrum", "--preset", "soybean-1997", "--grid", "32"],
        check=False,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2
    assert "--grid" in bad.stderr and "\n" not in bad.stderr.strip()
