"""phyllo.lut on one machine: the table's values against the exact solver, its
layout as xarray opens it, its independence of the chunking, the samplers, resuming,
retrieval, and the refusals (one line, no store made or changed)."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import phyllo
from phyllo.lut import _sampling, _store

xr = pytest.importorskip("xarray")
distributed = pytest.importorskip("distributed")
pytest.importorskip("zarr")
pytest.importorskip("scipy")

WL = [400.0, 450.0, 550.0, 680.0, 700.0]
VARY = {"chlorophyll_ug_cm2": (5.0, 80.0), "mesophyll_thickness_cm": (0.004, 0.012)}


@pytest.fixture(scope="module")
def client():
    """Two threads in this process, as ``client=None`` runs (the cluster tests run
    worker processes)."""
    cluster = distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        dashboard_address=":0",
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def make(client, path, **kw):
    args = {
        "model": "abm97",
        "vary": VARY,
        "samples": 200,
        "sides": "both",
        "wavelengths_nm": WL,
        "chunk": 64,
        "client": client,
        "store": str(path),
    }
    args.update(kw)
    return phyllo.lut(**args)


def test_the_store_has_the_documented_layout(client, tmp_path):
    ds = make(client, tmp_path / "t.zarr")
    assert ds.attrs["chunks_computed"] == 4
    ds = xr.open_zarr(tmp_path / "t.zarr")
    assert dict(ds.sizes) == {"sample": 200, "side": 2, "wavelength_nm": 5, "chunk": 4}
    for name in _store.SPECTRA:
        assert ds[name].dims == ("sample", "side", "wavelength_nm")
        assert ds[name].dtype == np.float32
        assert ds[name].encoding["chunks"] == (64, 2, 5)
    assert list(ds["side"].values) == ["adaxial", "abaxial"]
    assert list(ds["wavelength_nm"].values) == WL
    for key in phyllo.Leaf.preset("soybean-1997").to_dict():
        if key != "model":
            assert ds[key].dims == ("sample",), key
    for key in _store.DERIVED:
        assert ds[key].dims == ("sample",)
    assert np.all(ds["chunk_done"].values == 1)
    assert np.all(np.isfinite(ds["reflectance"].values))
    a = ds.attrs
    assert a["model"] == "abm97" and a["sampler"] == "sobol" and a["seed"] == 0
    assert a["phyllo_version"] == phyllo.__version__ and a["layout"] == 1
    assert json.loads(a["instrument"])["estimator"] == "exact"
    assert set(json.loads(a["vary"])) == set(VARY)
    # The contents of phyllo.invert, per sample.
    np.testing.assert_array_equal(
        ds["chlorophyll_ab_ug_cm2"].values, ds["chlorophyll_ug_cm2"].values
    )
    assert np.all(np.isnan(ds["water_cm"].values))


def test_values_are_the_exact_solvers_within_the_precision_kept(client, tmp_path):
    exact = make(client, tmp_path / "x.zarr", samples=24, chunk=10, table=False)
    tab = make(client, tmp_path / "t.zarr", samples=24, chunk=10)
    for i in (0, 7, 23):
        leaf = phyllo.Leaf.preset("soybean-1997").replace(
            chlorophyll_ug_cm2=float(exact["chlorophyll_ug_cm2"][i]),
            mesophyll_thickness_cm=float(exact["mesophyll_thickness_cm"][i]),
        )
        s = phyllo.spectrum(leaf, side="both", wavelengths_nm=WL, estimator="exact")
        for j, side in enumerate(("adaxial", "abaxial")):
            for q in ("reflectance", "transmittance"):
                fresh = getattr(s[side], q)
                stored = exact[q].values[i, j]
                # Without the depth table: the exact solver's values as stored.
                np.testing.assert_array_equal(stored, _store.as_stored(fresh, q))
                assert np.max(np.abs(stored - fresh)) <= 0.5 / _store.SCALE + 1e-9
                # With it: within the rounding and the interpolation.
                t = tab[q].values[i, j]
                assert np.max(np.abs(t - fresh)) < 2e-5
                assert np.max(np.abs(t - fresh)) < s[side].reflectance_se.max()


def test_the_analog_estimator_gives_each_sample_its_own_seeded_stream(client, tmp_path):
    from phyllo.lut._compute import sample_seed

    kw = {"samples": 6, "chunk": 4, "estimator": "analog", "tolerance": 0.02}
    ds = make(client, tmp_path / "a.zarr", wavelengths_nm=[550.0], **kw)
    again = make(client, tmp_path / "b.zarr", wavelengths_nm=[550.0], **kw)
    np.testing.assert_array_equal(ds["reflectance"].values, again["reflectance"].values)
    leaf = phyllo.Leaf.preset("soybean-1997").replace(
        chlorophyll_ug_cm2=float(ds["chlorophyll_ug_cm2"][5]),
        mesophyll_thickness_cm=float(ds["mesophyll_thickness_cm"][5]),
    )
    s = phyllo.spectrum(
        leaf, side="both", wavelengths_nm=[550.0], estimator="analog",
        tolerance=0.02, seed=sample_seed(0, 5),
    )  # fmt: skip
    np.testing.assert_array_equal(
        ds["reflectance"].values[5, 1],
        _store.as_stored(s["abaxial"].reflectance, "reflectance"),
    )
    assert json.loads(ds.attrs["instrument"])["estimator"] == "analog"


def test_the_chunking_and_the_worker_count_change_no_bit(client, tmp_path):
    a = make(client, tmp_path / "a.zarr", chunk=64)
    b = make(client, tmp_path / "b.zarr", chunk=37)
    for name in _store.SPECTRA + ("chlorophyll_ug_cm2",):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_every_model_tabulates_from_its_first_preset_dorsiventral_too(client, tmp_path):
    """A model named alone starts from its first preset (``phyllo.presets()``); the
    two-face model, with two absorbing layers, is solved exactly per sample."""
    vary = {
        "palisade_pigment_fraction": (0.3, 1.0),
        "chlorophyll_a_g_cm3": (0.002, 0.006),
    }
    ds = make(client, tmp_path / "d.zarr", model="dorsiventral", vary=vary, samples=4)
    base = phyllo.Leaf.preset("soybean-0219-dorsiventral")
    for i in range(4):
        leaf = base.replace(**{k: float(ds[k][i]) for k in vary})
        s = phyllo.spectrum(leaf, side="both", wavelengths_nm=WL, estimator="exact")
        for j, side in enumerate(("adaxial", "abaxial")):
            for q in ("reflectance", "transmittance"):
                np.testing.assert_array_equal(
                    ds[q].values[i, j], _store.as_stored(getattr(s[side], q), q)
                )


def test_a_rerun_computes_only_the_missing_chunks(client, tmp_path):
    path = tmp_path / "r.zarr"
    first = make(client, path)
    ref = {n: first[n].values for n in _store.SPECTRA}
    import zarr

    g = zarr.open_group(str(path), mode="r+", use_consolidated=False)
    g["chunk_done"][1] = 0
    g["chunk_done"][3] = 0
    g["reflectance"][64:128] = np.nan
    again = make(client, path)
    assert again.attrs["chunks_computed"] == 2
    for n in _store.SPECTRA:
        np.testing.assert_array_equal(again[n].values, ref[n])
    assert make(client, path).attrs["chunks_computed"] == 0


@pytest.mark.parametrize("sampler", ["sobol", "lhs", "random", "grid"])
def test_samplers_are_keyed_by_the_seed_and_stay_in_range(sampler):
    varied = _sampling.parse_vary("abm97", VARY, {})
    a = _sampling.draw("abm97", varied, 50, sampler, 3)
    b = _sampling.draw("abm97", varied, 50, sampler, 3)
    c = _sampling.draw("abm97", varied, 50, sampler, 4)
    for k, (lo, hi) in VARY.items():
        np.testing.assert_array_equal(a[k], b[k])
        assert a[k].min() >= lo and a[k].max() <= hi
    if sampler == "grid":
        assert len(a["chlorophyll_ug_cm2"]) == 49  # 7 x 7 <= 50
    else:
        assert not np.array_equal(a["chlorophyll_ug_cm2"], c["chlorophyll_ug_cm2"])


def test_lists_and_distributions_vary_too(client, tmp_path):
    from scipy import stats

    ds = make(
        client,
        tmp_path / "d.zarr",
        vary={
            "chlorophyll_ug_cm2": stats.truncnorm(-2, 2, loc=40, scale=10),
            "mesophyll_thickness_cm": [0.006, 0.008],
        },
        samples=32,
    )
    chl = ds["chlorophyll_ug_cm2"].values
    assert chl.min() >= 20 and chl.max() <= 60
    assert set(ds["mesophyll_thickness_cm"].values) == {0.006, 0.008}


def _image(refl):
    """An "image" of reflectance spectra (y, x, wavelength_nm), chunked with Dask."""
    return xr.DataArray(
        refl,
        dims=("y", "x", "wavelength_nm"),
        coords={"wavelength_nm": WL},
        name="reflectance",
    ).chunk({"y": 1})


def test_a_table_retrieves_the_leaves_it_holds(client, tmp_path):
    ds = make(client, tmp_path / "t.zarr", samples=256, chunk=128)
    truth = [5, 77, 190, 201, 13, 250]
    # An "image" of 2 x 3 pixels of table spectra, chunked with Dask.
    refl = ds["reflectance"].sel(side="adaxial").values[truth].reshape(2, 3, len(WL))
    measured = _image(refl)
    fit = phyllo.lut_retrieve(ds, measured, k=5)
    assert fit["sample"].dims == ("y", "x", "rank")
    np.testing.assert_array_equal(fit["sample"].values[..., 0].ravel(), truth)
    assert np.all(fit["rms"].values[..., 0] < 1e-9)
    assert np.all(np.diff(fit["rms"].values, axis=-1) >= 0)
    chl = ds["chlorophyll_ug_cm2"].values
    med = fit["chlorophyll_ug_cm2"].values.ravel()
    assert np.all(np.abs(med - chl[truth]) < 15)
    assert np.all(fit["chlorophyll_ug_cm2_spread"].values >= 0)
    # From the store's path, with both quantities and a subset of wavelengths.
    both = xr.Dataset(
        {
            q: xr.DataArray(
                ds[q].sel(side="abaxial").values[truth],
                dims=("pixel", "wavelength_nm"),
                coords={"wavelength_nm": WL},
            )
            for q in ("reflectance", "transmittance")
        }
    )
    fit = phyllo.lut_retrieve(
        str(tmp_path / "t.zarr"), both, k=1, side="abaxial", wavelengths_nm=WL[1:]
    )
    np.testing.assert_array_equal(fit["sample"].values[:, 0], truth)
    # A pixel with a value missing matches nothing; the others are unchanged.
    holes = refl.copy()
    holes[0, 1, 2] = np.nan
    holes[1, 2, :] = np.nan
    gappy = _image(holes)
    fit = phyllo.lut_retrieve(ds, gappy, k=5)
    best = fit["sample"].values[..., 0].ravel()
    assert best[1] == best[5] == -1
    np.testing.assert_array_equal(best[[0, 2, 3, 4]], np.array(truth)[[0, 2, 3, 4]])
    assert np.isnan(fit["rms"].values[0, 1]).all()
    assert np.isnan(fit["chlorophyll_ug_cm2"].values.ravel()[[1, 5]]).all()
    assert np.isfinite(fit["chlorophyll_ug_cm2"].values.ravel()[[0, 2, 3, 4]]).all()
    with pytest.raises(ValueError, match="invalid wavelengths_nm: 405"):
        phyllo.lut_retrieve(ds, measured, wavelengths_nm=[405.0])
    with pytest.raises(ValueError, match="invalid k"):
        phyllo.lut_retrieve(ds, measured, k=0)


BAD = [
    ({"vary": {"chlorophyl": (1.0, 2.0)}}, "unknown key 'chlorophyl'"),
    ({"vary": {"chlorophyll_ug_cm2": (50.0, 10.0)}}, "lo < hi"),
    ({"vary": {"chlorophyll_ug_cm2": (10.0, 500.0)}}, "the model's range"),
    ({"vary": {"chlorophyll_ug_cm2": [10.0, -1.0]}}, "the model's range"),
    ({"samples": 0}, "invalid samples: 0"),
    ({"samples": -5}, "invalid samples"),
    ({"sampler": "halton"}, "invalid sampler"),
    ({"estimator": "white"}, "invalid estimator"),
    ({"fixed": {"chlorophyll_ug_cm2": 3.0}}, "also fixed"),
    ({"wavelengths_nm": [300.0]}, "invalid wavelengths_nm"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_bad_input_is_one_line_and_no_store(tmp_path, change, message):
    path = tmp_path / "bad.zarr"
    args = {
        "model": "abm97",
        "vary": VARY,
        "samples": 10,
        "store": str(path),
        "client": "x",
    }
    args.update(change)
    with pytest.raises(ValueError, match=message) as e:
        phyllo.lut(**args)
    assert "\n" not in str(e.value)
    assert os.listdir(tmp_path) == []


def test_a_distribution_beyond_the_models_range_is_refused(tmp_path):
    from scipy import stats

    with pytest.raises(ValueError, match="the model's range"):
        phyllo.lut(
            "abm97",
            vary={"chlorophyll_ug_cm2": stats.norm(5.0, 10.0)},
            samples=64,
            store=str(tmp_path / "n.zarr"),
        )
    assert os.listdir(tmp_path) == []


def test_an_unreachable_scheduler_is_refused_within_seconds(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="invalid scheduler: tcp://127.0.0.1"):
        phyllo.lut(
            "abm97",
            vary=VARY,
            samples=10,
            client=f"tcp://127.0.0.1:{port}",
            store=str(tmp_path / "u.zarr"),
        )
    assert time.monotonic() - t0 < 10
    assert os.listdir(tmp_path) == []


def test_another_calls_store_is_refused_unchanged(client, tmp_path):
    path = tmp_path / "s.zarr"
    make(client, path, samples=20, chunk=10)

    def snapshot():
        return {
            os.path.join(r, f): os.path.getmtime(os.path.join(r, f))
            for r, _, fs in os.walk(path)
            for f in fs
        }

    before = snapshot()
    with pytest.raises(ValueError, match="made by another call") as e:
        make(client, path, samples=20, chunk=10, seed=1)
    assert "its seed is 0" in str(e.value)
    (tmp_path / "other.zarr").mkdir()
    with pytest.raises(ValueError, match="not a phyllo look-up table|not a Zarr"):
        make(client, tmp_path / "other.zarr", samples=20)
    assert snapshot() == before


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "phyllo.lut", *args],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--vary", "nope=1:2"], "phyllo lut: invalid --vary: unknown key 'nope'"),
        (["--vary", "chlorophyll_ug_cm2=9:3"], "lo < hi"),
        (
            ["--vary", "chlorophyll_ug_cm2=5:10,chlorophyll_ug_cm2=50:60"],
            "phyllo lut: invalid --vary: chlorophyll_ug_cm2 given twice",
        ),
        (["--vary", "chlorophyll_ug_cm2=1:900"], "the model's range"),
        (["--vary", "chlorophyll_ug_cm2=1:9", "--samples", "0"], "invalid --samples"),
        (["--vary", "chlorophyll_ug_cm2"], "invalid --vary"),
    ],
)
def test_the_cli_refuses_with_one_line_and_exit_2(tmp_path, args, message):
    out = tmp_path / "c.zarr"
    r = run_cli("--model", "abm97", *args, "--out", str(out))
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not out.exists()


def test_the_cli_makes_a_table_and_prints_its_path_and_summary(tmp_path):
    out = tmp_path / "c.zarr"
    args = ["--model", "abm97", "--vary", "chlorophyll_ug_cm2=5:80"]
    args += ["--samples", "40", "--wavelengths", "500:700:100", "--workers", "1"]
    r = run_cli(*args, "--chunk", "20", "--out", str(out))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == str(out) and "computed 2 of 2 chunks" in lines[1]
    assert "40 samples x 1 side x 3 wavelengths" in lines[1]
    ds = xr.open_zarr(out)
    assert ds.sizes["sample"] == 40 and list(ds["wavelength_nm"].values) == [
        500.0,
        600.0,
        700.0,
    ]
    assert ds.attrs["command"].startswith("phyllo lut --model abm97")
    r = run_cli(*args, "--chunk", "10", "--out", str(out))
    assert r.returncode == 2 and "invalid --out" in r.stderr and "chunk" in r.stderr
