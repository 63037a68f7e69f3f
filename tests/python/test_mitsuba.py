"""The Mitsuba 3 plugin ``phyllo_leaf`` (phyllo.mitsuba) and the render demo.

A leaf that fills the view of a camera looking down at its face, under a uniform sky
with a black plane hiding one hemisphere, shows the sky's radiance times its
reflectance (the plane below it: front-lit) or its transmittance (the plane above the
camera: back-lit), both at the camera's angle (reciprocity). So the rendered leaf must
match, pixel by pixel in the mean, a Lambertian plate whose reflectance spectrum is the
spectrophotometer's R (or T) of the leaf at normal incidence, collimated; both are
rendered with the same sampler seed, and the tolerance is 4 standard errors of the
mean pixel difference.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from phyllo import _llvm

_llvm.use_default_libllvm()  # before Dr.Jit is imported, as phyllo.mitsuba does

mi = pytest.importorskip(
    "mitsuba", reason="mitsuba is not installed: pip install 'phyllo[mitsuba]'"
)

import phyllo
import phyllo.mitsuba as pm
import phyllo.render

# A test render in a subprocess decides (an old libLLVM would abort this process).
LLVM = pytest.param(
    "llvm_ad_spectral",
    marks=pytest.mark.skipif(
        not pm.llvm_available(),
        reason=f"{_llvm.probe().describe()}; to run these, {_llvm.REMEDY}",
    ),
)
VARIANTS = ["scalar_spectral", LLVM]
PRESET = "soybean-1997"
#: The wavelengths Mitsuba's spectral variants sample, nm.
MITSUBA_NM = (360.0, 830.0)


@pytest.fixture(params=VARIANTS)
def variant(request: pytest.FixtureRequest) -> str:
    mi.set_variant(request.param)
    pm.register()
    return request.param


def _camera(width: int, spp: int, fov_deg: float, height_m: float) -> dict:
    return {
        "type": "perspective",
        "fov": fov_deg,
        "to_world": mi.ScalarTransform4f().look_at(
            origin=[0, 0, height_m], target=[0, 0, 0], up=[0, 1, 0]
        ),
        "film": {
            "type": "hdrfilm",
            "width": width,
            "height": width,
            "rfilter": {"type": "box"},
        },
        "sampler": {"type": "independent", "sample_count": spp},
    }


def _render(scene: dict, seed: int) -> np.ndarray:
    """The rendered pixels, (pixels, 3) linear sRGB."""
    return np.array(mi.render(mi.load_dict(scene), seed=seed)).reshape(-1, 3)


def test_plugin_is_two_sided_and_reflects_and_transmits(variant: str) -> None:
    bsdf = mi.load_dict({"type": pm.PLUGIN, "preset": PRESET})
    flags = bsdf.flags()
    for flag in ("Reflection", "Transmission", "FrontSide", "BackSide"):
        assert mi.has_flag(flags, getattr(mi.BSDFFlags, flag)), flag
    assert bsdf.component_count() == 2


def test_plugin_refuses_bad_parameters() -> None:
    mi.set_variant("scalar_spectral")
    pm.register()
    cases = [
        ({}, "exactly one of 'preset'"),
        ({"preset": PRESET, "leaf": "leaf.toml"}, "exactly one of 'preset'"),
        ({"preset": "no-such-leaf"}, "no-such-leaf"),
        ({"leaf": "/no/such/leaf.toml"}, "leaf: '/no/such/leaf.toml'"),
        ({"preset": PRESET, "seed": -1}, "seed: -1"),
        ({"preset": PRESET, "roulette": 3}, "roulette: 3"),
    ]
    for params, message in cases:
        with pytest.raises(RuntimeError, match=message):
            mi.load_dict({"type": pm.PLUGIN, **params})


def test_import_without_mitsuba_says_how_to_install_it() -> None:
    code = (
        "import sys; sys.modules['mitsuba'] = None\n"
        "try:\n    import phyllo.mitsuba\n"
        "except ImportError as e:\n    print(e)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out == "phyllo.mitsuba needs Mitsuba 3: pip install 'phyllo[mitsuba]'\n"


def test_register_refuses_rgb_variants() -> None:
    mi.set_variant("scalar_rgb")
    with pytest.raises(ValueError, match="invalid Mitsuba variant for phyllo_leaf"):
        pm.register()


def _sunlit_leaf(spp: int) -> dict:
    """A leaf under a sun at 30 degrees from its normal and a dim sky, seen from
    above at 20 degrees."""
    t = mi.ScalarTransform4f()
    sensor = _camera(32, spp, 30.0, 2.0)
    sensor["to_world"] = t.look_at(
        origin=[0, -0.7, 1.9], target=[0, 0, 0], up=[0, 0, 1]
    )
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 4},
        "sensor": sensor,
        "leaf": {
            "type": "rectangle",
            "to_world": t.scale(3.0),
            "bsdf": {"type": pm.PLUGIN, "preset": PRESET},
        },
        "sun": {
            "type": "directional",
            "direction": [0.0, 0.5, -0.866],
            "irradiance": {"type": "d65", "scale": 3.0},
        },
        "sky": {
            "type": "constant",
            "radiance": {"type": "rgb", "value": [0.1, 0.15, 0.3]},
        },
    }


def test_tiny_scene_renders_reproducibly(variant: str) -> None:
    scene = _sunlit_leaf(spp=4)
    first, second = _render(scene, seed=3), _render(scene, seed=3)
    assert np.all(np.isfinite(first))
    # (single pixels may be negative: spectral samples outside the sRGB gamut)
    red, green, blue = first.mean(axis=0)
    assert green > max(red, blue) and blue > 0  # a green leaf, lit
    np.testing.assert_array_equal(first, second)


def _plate_scene(bsdf: dict, lit: str, spp: int, up: str = "adaxial") -> dict:
    """A huge plate at z = 0, its side ``up`` toward the camera 0.5 m above; a black
    plane hides the sky below the plate (``lit="front"``) or above the camera
    (``"back"``)."""
    t = mi.ScalarTransform4f()
    plate = t.scale(200.0) if up == "adaxial" else t.rotate([1, 0, 0], 180).scale(200.0)
    hide_z = -0.5 if lit == "front" else 1.0
    black = {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.0}}
    return {
        "type": "scene",
        # single scattering; the leaf's sample() alone (bsdf_samples) is under test
        "integrator": {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1},
        "sensor": _camera(32, spp, 6.0, 0.5),
        "plate": {"type": "rectangle", "to_world": plate, "bsdf": bsdf},
        "hide": {
            "type": "rectangle",
            "to_world": t.translate([0, 0, hide_z]).scale(200.0),
            "bsdf": black,
        },
        "sky": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
    }


def _clamped_spectrum(wavelengths_nm: np.ndarray, values: np.ndarray) -> dict:
    """An irregular spectrum over Mitsuba's 360-830 nm, constant beyond the data (as
    the plugin clamps wavelengths)."""
    pts = list(zip(wavelengths_nm, values))
    if wavelengths_nm[0] > MITSUBA_NM[0]:
        pts.insert(0, (MITSUBA_NM[0], values[0]))
    if wavelengths_nm[-1] < MITSUBA_NM[1]:
        pts.append((MITSUBA_NM[1], values[-1]))
    return {"type": "spectrum", "value": [(float(w), float(v)) for w, v in pts]}


@pytest.mark.parametrize("side", ["adaxial", "abaxial"])
@pytest.mark.parametrize("strategy", ["walk", "table"])
def test_front_lit_leaf_shows_R_and_back_lit_shows_T(
    variant: str, strategy: str, side: str
) -> None:
    """``side``: the side of the leaf toward the camera (the shading normal is the
    adaxial side's)."""
    _front_and_back(PRESET, variant, strategy, side)


def test_a_dorsiventral_leaf_seen_from_below_shows_its_abaxial_R_and_T() -> None:
    """phyllo's two-face model through the plugin's sampler, from the face that
    differs from ABM-B's."""
    mi.set_variant("scalar_spectral")
    pm.register()
    _front_and_back("soybean-0219-dorsiventral", "scalar_spectral", "walk", "abaxial")


def _front_and_back(preset: str, variant: str, strategy: str, side: str) -> None:
    """The leaf of ``preset`` rendered front-lit and back-lit with ``side`` toward the
    camera matches plates of its exact R and T."""
    leaf = phyllo.Leaf.preset(preset)
    lo, hi = phyllo.Bsdf(leaf).wavelength_range_nm
    lo, hi = max(lo, MITSUBA_NM[0]), min(hi, MITSUBA_NM[1])
    wl = np.linspace(lo, hi, round((hi - lo) / 2.0) + 1)
    exact = phyllo.spectrum(
        leaf,
        side=side,
        wavelengths_nm=wl,
        incidence_deg=0.0,
        source="collimated",
        estimator="exact",
    )[side]
    spp = 16 if variant.startswith("llvm") else 4
    bsdf = mi.load_dict({"type": pm.PLUGIN, "preset": preset, "seed": 5})
    means = {}
    for lit, values in (("front", exact.reflectance), ("back", exact.transmittance)):
        plate = {"type": "diffuse", "reflectance": _clamped_spectrum(wl, values)}
        scenes = [_plate_scene(bsdf, lit, spp, side), _plate_scene(plate, "front", spp)]
        if strategy == "table":  # eval() and pdf() alone
            for s in scenes:
                s["integrator"] = {
                    "type": "direct",
                    "emitter_samples": 1,
                    "bsdf_samples": 0,
                }
        rendered, reference = (_render(s, seed=11) for s in scenes)
        diff = rendered - reference
        se = diff.std(axis=0, ddof=1) / np.sqrt(len(diff))
        assert np.all(se > 0)
        assert np.all(np.abs(diff.mean(axis=0)) < 4 * se), (lit, diff.mean(0), se)
        means[lit] = (rendered.mean(axis=0), reference.mean(axis=0))
    # the rendered colours order as R and T do, band by band
    (front, ref_r), (back, ref_t) = means["front"], means["back"]
    assert np.array_equal(np.sign(front - back), np.sign(ref_r - ref_t))


def test_render_cli_writes_a_png(tmp_path, capsys) -> None:
    out = tmp_path / "leaf.png"
    variant = phyllo.render.default_variant()
    code = phyllo.render.main(
        [
            "--preset",
            PRESET,
            "--out",
            str(out),
            "--spp",
            "1",
            "--resolution",
            "48x32",
            "--variant",
            variant,
        ]
    )
    assert code == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(out) in capsys.readouterr().out
    bitmap = mi.Bitmap(str(out))
    assert (bitmap.width(), bitmap.height()) == (48, 32)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--preset", "nope"], "nope"),
        (["--preset", PRESET, "--spp", "0"], "spp: 0"),
        (["--preset", PRESET, "--resolution", "48by32"], "WIDTHxHEIGHT"),
        (["--preset", PRESET, "--variant", "scalar_rgb"], "invalid choice"),
    ],
)
def test_render_cli_refuses_bad_input_in_one_line(
    tmp_path, capsys, args, message
) -> None:
    out = tmp_path / "leaf.png"
    with pytest.raises(SystemExit) as exit_info:
        code = phyllo.render.main([*args, "--out", str(out)])
        raise SystemExit(code)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()
