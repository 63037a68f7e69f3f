"""The spectrophotometer from Python: shapes, conservation, reproducibility, the
paper's face/back fact, and refusals of bad arguments."""

import math
import threading
import time

import numpy as np
import pytest

import phyllo

FIELDS = (
    "wavelength_nm",
    "reflectance",
    "reflectance_se",
    "transmittance",
    "transmittance_se",
    "absorptance",
    "absorptance_se",
)


def test_spectrum_has_one_array_per_quantity_and_side(small_spectrum):
    assert small_spectrum.sides == ("adaxial", "abaxial")
    assert len(small_spectrum) == 2 and "adaxial" in small_spectrum
    assert small_spectrum.rays == 20_000
    for s in small_spectrum:
        for f in FIELDS:
            a = getattr(s, f)
            assert (
                isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (5,)
            )
            assert not a.flags.writeable
        np.testing.assert_array_equal(s.wavelength_nm, [450, 500, 550, 600, 650])


def test_reflectance_transmittance_and_absorptance_sum_to_one(small_spectrum):
    for s in small_spectrum:
        np.testing.assert_allclose(
            s.reflectance + s.transmittance + s.absorptance, 1.0, atol=1e-12
        )
        for v, se in [
            (s.reflectance, s.reflectance_se),
            (s.transmittance, s.transmittance_se),
        ]:
            assert np.all((v > 0) & (v < 1))
            np.testing.assert_allclose(se, np.sqrt(v * (1 - v) / (20_000 - 1)))


def test_default_grid_and_single_side(soybean):
    s = phyllo.spectrum(soybean, rays=1_000)
    assert s.sides == ("adaxial",)
    np.testing.assert_array_equal(
        s["adaxial"].wavelength_nm, soybean.default_wavelengths_nm()
    )
    with pytest.raises(KeyError, match="abaxial"):
        s["abaxial"]


def test_tolerance_sets_the_rays(soybean):
    s = phyllo.spectrum(soybean, wavelengths_nm=550, tolerance=0.01)
    assert (
        s.rays == phyllo.rays_for_tolerance(0.01) == math.ceil(1.96**2 / (4 * 0.01**2))
    )
    assert s.instrument["tolerance"] == 0.01
    assert phyllo.rays_for_tolerance(0.001) == 960_400
    assert (
        phyllo.spectrum(soybean, wavelengths_nm=550, rays=100).instrument["tolerance"]
        is None
    )


def test_instrument_records_how_it_was_measured(small_spectrum):
    assert small_spectrum.instrument == {
        "name": "spectrophotometer",
        "source": "disk",
        "incidence_deg": 8.0,
        "rays": 20_000,
        "tolerance": None,
        "seed": 7,
        "estimator": "analog",
        "roulette": False,
    }
    assert small_spectrum.leaf == phyllo.Leaf.preset("soybean-1997").to_dict()


def _arrays(spec):
    return [getattr(s, f) for s in spec for f in FIELDS]


def test_same_seed_gives_identical_arrays(soybean):
    kw = {"side": "both", "wavelengths_nm": [500, 550], "rays": 30_000, "seed": 11}
    a, b = phyllo.spectrum(soybean, **kw), phyllo.spectrum(soybean, **kw)
    for x, y in zip(_arrays(a), _arrays(b)):
        np.testing.assert_array_equal(x, y)
    c = phyllo.spectrum(soybean, **{**kw, "seed": 12})
    assert not np.array_equal(a["adaxial"].reflectance, c["adaxial"].reflectance)


def test_thread_count_never_changes_a_result(soybean):
    kw = {"side": "both", "wavelengths_nm": [450, 550, 680], "rays": 50_000, "seed": 3}
    one = phyllo.spectrum(soybean, threads=1, **kw)
    two = phyllo.spectrum(soybean, threads=2, **kw)
    for x, y in zip(_arrays(one), _arrays(two)):
        np.testing.assert_array_equal(x, y)


def test_abaxial_reflects_more_than_adaxial_at_550_nm(soybean):
    # Spec 5 / paper Fig. 6: the back of the soybean leaf reflects more than its face.
    s = phyllo.spectrum(soybean, side="both", wavelengths_nm=550, rays=200_000, seed=5)
    ad, ab = s["adaxial"], s["abaxial"]
    diff = ab.reflectance[0] - ad.reflectance[0]
    se = math.hypot(ab.reflectance_se[0], ad.reflectance_se[0])
    assert diff > 4 * se, (diff, se)


def test_collimated_source_and_other_incidences_run(soybean):
    for source in ("disk", "collimated"):
        for inc in (0.0, 45.0, 89.0):
            s = phyllo.spectrum(
                soybean,
                wavelengths_nm=550,
                rays=2_000,
                source=source,
                incidence_deg=inc,
            )
            assert (
                s.instrument["source"] == source
                and s.instrument["incidence_deg"] == inc
            )


def test_wavelengths_accept_numbers_lists_and_arrays(soybean):
    for w in (
        550,
        550.0,
        [550],
        (550.0,),
        np.array([550.0]),
        np.array([550]),
        np.float32(550),
    ):
        s = phyllo.spectrum(soybean, wavelengths_nm=w, rays=500)
        np.testing.assert_array_equal(s["adaxial"].wavelength_nm, [550.0])


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"side": "top"}, ["side", "top", "adaxial, abaxial or both"]),
        ({"rays": 0}, ["rays", "0", "from 1 to 10^12"]),
        ({"rays": -5}, ["rays", "-5", "from 1 to 10^12"]),
        ({"incidence_deg": 90.0}, ["incidence_deg", "90", "< 90"]),
        ({"incidence_deg": math.nan}, ["incidence_deg", "NaN"]),
        ({"incidence_deg": -1.0}, ["incidence_deg", "-1"]),
        ({"wavelengths_nm": 2600}, ["wavelength", "2600"]),
        ({"wavelengths_nm": [550, math.nan]}, ["wavelength", "NaN"]),
        ({"wavelengths_nm": []}, ["wavelengths"]),
        ({"wavelengths_nm": "red"}, ["wavelengths_nm", "red"]),
        ({"tolerance": 0.0, "rays": None}, ["tolerance", "0", "from 1e-6 to 0.5"]),
        ({"tolerance": math.nan, "rays": None}, ["tolerance", "NaN"]),
        ({"source": "laser"}, ["source", "laser", "disk or collimated"]),
        ({"seed": -1}, ["seed", "-1"]),
        ({"threads": 0}, ["threads", "0", "from 1 to 1024"]),
    ],
)
def test_bad_argument_is_a_one_line_value_error_naming_the_field(
    soybean, kwargs, words
):
    with pytest.raises(ValueError) as info:
        phyllo.spectrum(soybean, **{"rays": 100, **kwargs})
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_long_run_releases_the_interpreter(soybean):
    # While a run is going on another thread, this thread keeps running Python.
    done = threading.Event()
    worker = threading.Thread(
        target=lambda: (
            phyllo.spectrum(soybean, wavelengths_nm=550, rays=3_000_000, threads=1),
            done.set(),
        )
    )
    ticks = 0
    worker.start()
    while not done.is_set() and worker.is_alive():
        time.sleep(0.005)
        ticks += 1
    worker.join()
    assert done.is_set()
    assert ticks >= 10, ticks


def test_ctrl_c_stops_a_long_run_with_keyboard_interrupt(soybean):
    import os
    import signal

    if (
        not hasattr(signal, "SIGINT")
        or threading.current_thread() is not threading.main_thread()
    ):
        pytest.skip("needs SIGINT on the main thread")
    # Python's own Ctrl-C handler, whatever an earlier test in this process left.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        start = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()
            # 4 x 10^8 walks: about a minute of work, unless stopped.
            phyllo.spectrum(
                soybean, side="both", wavelengths_nm=[500, 550, 600], rays=200_000_000
            )
        assert time.monotonic() - start < 5.0
    finally:
        signal.signal(signal.SIGINT, previous)
    # The extension is usable again at once.
    assert phyllo.spectrum(soybean, wavelengths_nm=550, rays=100).rays == 100


@pytest.mark.parametrize("estimator", ["analog", "white", "exact"])
def test_absorptance_se_round_trips_through_json_and_csv_for_every_estimator(
    soybean, estimator
):
    """Every field of a spectrum survives its JSON and CSV, the absorptance's
    standard error included (each estimator's own, not rebuilt by a formula)."""
    rays = {} if estimator == "exact" else {"rays": 20_000}
    s = phyllo.spectrum(
        soybean, side="both", wavelengths_nm=[450.0, 550.0], estimator=estimator,
        **rays,
    )  # fmt: skip
    back = phyllo.Spectrum.from_json(s.to_json())
    rows = [line.split(",") for line in s.to_csv().splitlines()]
    assert rows[0][-1] == "absorptance_se"
    for k, side in enumerate(("adaxial", "abaxial")):
        a, b = s[side], back[side]
        for name in ("reflectance", "reflectance_se", "absorptance", "absorptance_se"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert np.all(a.absorptance_se > 0)
        csv_se = [float(r[-1]) for r in rows[1:] if r[0] == side]
        np.testing.assert_array_equal(csv_se, a.absorptance_se)
