"""A picture of the leaf in a renderer: a few leaves under the sun, with Mitsuba 3.

``python -m phyllo.render --preset soybean-1997 --out leaf.png`` (and ``phyllo render``,
which runs exactly that) renders a small soybean-like shoot: leaflets of one leaf
outline, some with their face to the sun and the camera (front-lit: the camera sees
the leaf's reflectance), some seen against the sun (back-lit: the camera sees its
transmittance), a sun-like directional emitter (CIE D65), a dim blue sky and dark
soil. Every leaflet is the ``phyllo_leaf`` BSDF of :mod:`phyllo.mitsuba` with its
adaxial side up. The preview default (480 x 320 pixels, 16 samples per pixel) takes
well under a minute on 2 cores in ``llvm_ad_spectral``.

Without ``--variant`` it renders in ``llvm_ad_spectral`` where a test render in that
variant works (:func:`phyllo._llvm.probe`, in a subprocess: an old libLLVM aborts the
process that compiles with it), else in ``scalar_spectral``, saying why in one line on
stderr; ``--variant llvm_ad_spectral`` where it cannot render is refused in one line
(exit code 2).

From Python: :func:`render` (the same options as keywords); :func:`scene` returns the
loaded Mitsuba scene for your own renders.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phyllo import _llvm
from phyllo._errors import bad_input
from phyllo._phyllo import Leaf, presets
from phyllo._utils import ArgumentParser, OutputFile, run_command

__all__ = ["VARIANTS", "default_variant", "main", "render", "scene"]

#: The variants :func:`render` offers, in order of preference.
VARIANTS = ("llvm_ad_spectral", "scalar_spectral")

#: Leaflets: (base point (m), length (m), yaw, pitch, roll (degrees)). Local frame of
#: a leaflet: base at the origin, midrib along +x, adaxial normal +z; yaw turns the
#: midrib about the vertical, pitch raises the tip, roll turns about the midrib.
#: Three trifoliate leaves: the near-horizontal leaflets face the sun and the camera
#: (front-lit); the steep ones face the camera with the sun behind them (back-lit).
_LEAFLETS = (
    ((0.00, 0.05, 0.62), 0.55, 30.0, 72.0, 0.0),
    ((0.00, 0.05, 0.62), 0.46, 185.0, 8.0, -22.0),
    ((0.00, 0.05, 0.62), 0.46, -10.0, 12.0, 22.0),
    ((0.30, 0.50, 0.40), 0.50, 60.0, 5.0, 10.0),
    ((0.30, 0.50, 0.40), 0.42, -40.0, 15.0, 20.0),
    ((-0.35, 0.40, 0.50), 0.50, 40.0, 68.0, 0.0),
    ((-0.35, 0.40, 0.50), 0.42, 150.0, 15.0, -20.0),
)
#: The stem and the petioles: (from, to) in m, 11 mm thick.
_STEMS_M = (
    ((0.0, 0.05, 0.0), (0.0, 0.05, 0.62)),
    ((0.0, 0.05, 0.22), (0.30, 0.50, 0.40)),
    ((0.0, 0.05, 0.34), (-0.35, 0.40, 0.50)),
)
#: Toward the sun (normalised when used): to the right, a little behind, 48 degrees up.
_SUN_TOWARD = (0.6, 0.3, 0.74)
_SUN_D65_SCALE = 9.0  # irradiance, D65 units
_SKY_RGB = (0.20, 0.30, 0.55)  # radiance
_SOIL_RGB = (0.06, 0.04, 0.025)
_STEM_RGB = (0.12, 0.16, 0.05)
_CAMERA_ORIGIN_M = (0.15, -1.7, 1.75)
_CAMERA_TARGET_M = (0.0, 0.3, 0.5)
_CAMERA_FOV_DEG = 38.0
#: Samples (pixels x spp) per rendering pass.
_PASS_SAMPLES = 1 << 20


def default_variant() -> str:
    """``llvm_ad_spectral`` where it renders (a test render in a subprocess,
    :func:`phyllo._llvm.probe`, once per process), else ``scalar_spectral``."""
    return VARIANTS[0] if _llvm.probe().usable else VARIANTS[1]


def _variant(variant: str | None) -> tuple[str, str | None]:
    """The variant to render in, and a line saying why where it is not the default's
    first choice. ``None``: :func:`default_variant`. Raises ``ValueError`` for an
    unknown variant, or an LLVM one that cannot render here (Dr.Jit would abort the
    process)."""
    if variant is not None and variant not in VARIANTS:
        raise bad_input(
            f"invalid variant: {variant!r} (allowed: {', '.join(VARIANTS)})"
        )
    if variant is not None and not variant.startswith("llvm"):
        return variant, None
    verdict = _llvm.probe()
    if verdict.usable:
        return variant or VARIANTS[0], None
    if variant is not None:
        raise bad_input(
            f"invalid variant: {variant!r} (it cannot render here: {verdict.reason}; "
            f"{_llvm.REMEDY}; allowed here: scalar_spectral)"
        )
    return VARIANTS[1], (
        f"using scalar_spectral (much slower): {verdict.describe()}; to use "
        f"{VARIANTS[0]}, {_llvm.REMEDY}"
    )


def _outline_mesh(
    rows: int = 28, half_columns: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """A leaflet of length 1 in its local frame: vertices (n, 3) and faces (m, 3).

    Ovate with a pointed tip: half-width ``0.27 * g(s) / max g`` along the midrib
    ``s`` in [0, 1], ``g(s) = sqrt(s) * (1 - s)**0.9``; the halves fold up from the
    midrib (``z = 0.18 |y|``) and the tip droops (``z -= 0.12 s^2``). One fan closes
    the base and one the tip; faces wind so that the geometric normal is +z.
    """
    s = np.linspace(0.0, 1.0, rows + 2)[1:-1]
    g = np.sqrt(s) * (1.0 - s) ** 0.9
    half_width = 0.27 * g / g.max()
    v = np.linspace(-1.0, 1.0, 2 * half_columns + 1)
    x = np.repeat(s, v.size)
    y = (half_width[:, None] * v[None, :]).ravel()
    z = 0.18 * np.abs(y) - 0.12 * x**2
    grid = np.stack([x, y, z], axis=1)
    base = np.array([[0.0, 0.0, 0.0]])
    tip = np.array([[1.0, 0.0, -0.12]])
    vertices = np.concatenate([grid, base, tip])
    cols = v.size
    b, t = rows * cols, rows * cols + 1
    faces = []
    for i in range(rows - 1):
        for j in range(cols - 1):
            a, c = i * cols + j, (i + 1) * cols + j
            faces += [(a, c, a + 1), (c, c + 1, a + 1)]
    last = (rows - 1) * cols
    for j in range(cols - 1):
        faces += [(b, j, j + 1), (last + j, t, last + j + 1)]
    return vertices, np.array(faces, dtype=np.uint32)


def _mesh(
    mi: Any, name: str, vertices: np.ndarray, faces: np.ndarray, bsdf: Any
) -> Any:
    """A Mitsuba mesh with smooth vertex normals and the given BSDF."""
    mesh = mi.Mesh(name, len(vertices), len(faces), has_vertex_normals=True)
    params = mi.traverse(mesh)
    params["vertex_positions"] = type(params["vertex_positions"])(
        np.ascontiguousarray(vertices, dtype=np.float32).ravel()
    )
    params["faces"] = type(params["faces"])(faces.ravel())
    params.update()
    mesh.recompute_vertex_normals()
    mesh.set_bsdf(bsdf)
    return mesh


def _placed(mi: Any, vertices: np.ndarray, leaflet: tuple) -> np.ndarray:
    base, length, yaw, pitch, roll = leaflet
    to_world = (
        mi.ScalarTransform4f()
        .translate(list(base))
        .rotate([0, 0, 1], yaw)
        .rotate([0, 1, 0], -pitch)
        .rotate([1, 0, 0], roll)
        .scale(length)
    )
    m = np.array(to_world.matrix, dtype=np.float64)
    return vertices @ m[:3, :3].T + m[:3, 3]


def _leaf_props(leaf: str | os.PathLike[str], model: str | None) -> dict[str, Any]:
    """The ``phyllo_leaf`` parameters of a preset name or a leaf file (checked here,
    so that a bad one gets phyllo's one-line error, not Mitsuba's wrapped one)."""
    if not isinstance(leaf, os.PathLike) and leaf in {p["name"] for p in presets()}:
        if model is not None:
            raise bad_input(
                f"invalid model: {model!r} (allowed: only with a leaf file)"
            )
        return {"preset": str(leaf)}
    path = os.fspath(leaf)
    if not os.path.isfile(path):
        names = ", ".join(p["name"] for p in presets())
        raise bad_input(
            f"invalid leaf: {path!r} (allowed: a preset, {names}, or a readable file)"
        )
    Leaf.from_file(path, model=model)
    props: dict[str, Any] = {"leaf": os.path.abspath(path)}
    if model is not None:
        props["model"] = model
    return props


def scene(
    leaf: str | os.PathLike[str],
    *,
    resolution_px: tuple[int, int] = (480, 320),
    spp: int = 16,
    seed: int = 0,
    model: str | None = None,
) -> Any:
    """The demo scene in the current Mitsuba variant (set it first, then
    :func:`phyllo.mitsuba.register`): ``leaf`` is a preset name or a leaf file."""
    import mitsuba as mi

    width, height = resolution_px
    leaf_bsdf = mi.load_dict(
        {"type": "phyllo_leaf", "seed": seed, **_leaf_props(leaf, model)}
    )
    outline, faces = _outline_mesh()
    sun = np.array(_SUN_TOWARD) / np.linalg.norm(_SUN_TOWARD)
    stem = {"type": "diffuse", "reflectance": {"type": "rgb", "value": _STEM_RGB}}
    objects: dict[str, Any] = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "sensor": {
            "type": "perspective",
            "fov": _CAMERA_FOV_DEG,
            "to_world": mi.ScalarTransform4f().look_at(
                origin=list(_CAMERA_ORIGIN_M),
                target=list(_CAMERA_TARGET_M),
                up=[0, 0, 1],
            ),
            "film": {
                "type": "hdrfilm",
                "width": width,
                "height": height,
                "rfilter": {"type": "gaussian"},
            },
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
        },
        "sun": {
            "type": "directional",
            "direction": (-sun).tolist(),
            "irradiance": {"type": "d65", "scale": _SUN_D65_SCALE},
        },
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": _SKY_RGB}},
        "soil": {
            "type": "disk",
            "to_world": mi.ScalarTransform4f().scale([30, 30, 1]),
            "bsdf": {
                "type": "diffuse",
                "reflectance": {"type": "rgb", "value": _SOIL_RGB},
            },
        },
    }
    for k, (p0, p1) in enumerate(_STEMS_M):
        objects[f"stem{k}"] = {
            "type": "cylinder",
            "p0": list(p0),
            "p1": list(p1),
            "radius": 0.011,
            "bsdf": stem,
        }
    for k, leaflet in enumerate(_LEAFLETS):
        objects[f"leaflet{k}"] = _mesh(
            mi, f"leaflet{k}", _placed(mi, outline, leaflet), faces, leaf_bsdf
        )
    return mi.load_dict(objects)


def render(
    leaf: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    spp: int = 16,
    resolution_px: tuple[int, int] = (480, 320),
    variant: str | None = None,
    seed: int = 0,
    model: str | None = None,
) -> Path:
    """Render the demo scene to the PNG ``out`` and return its absolute path.

    ``out`` is checked before anything starts and written as the command line
    writes its files (a regular file atomically, keeping its permissions; a named
    pipe or a device in place).

    ``leaf``: a preset name (``phyllo.presets()``) or the path of a leaf file
    (``model`` for a reference JSON file); ``spp``: samples per pixel;
    ``resolution_px``: (width, height) in pixels; ``variant``: a Mitsuba variant of
    :data:`VARIANTS` (default :func:`default_variant`); ``seed``: of the sampler and
    the leaf's walks. Raises ``ValueError`` for a bad value, and for an LLVM variant
    that cannot render here; where ``variant`` is None and ``llvm_ad_spectral``
    cannot render, it renders in ``scalar_spectral`` with a ``RuntimeWarning`` saying
    why.
    """
    target = _checked(leaf, out, spp, resolution_px, seed, model)
    variant, note = _variant(variant)
    if note is not None:
        warnings.warn(note, RuntimeWarning, stacklevel=2)
    # Dr.Jit's own messages about a libLLVM it could not load would repeat, less
    # clearly, what the probe's verdict says
    with _llvm.quiet_llvm_loader():
        import mitsuba as mi

        from phyllo import mitsuba as pm

    mi.set_variant(variant)
    pm.register()
    loaded = scene(
        leaf,
        resolution_px=(resolution_px[0], resolution_px[1]),
        spp=spp,
        seed=seed,
        model=model,
    )
    # JIT variants hold a wavefront of every sample of a pass: passes of at most
    # _PASS_SAMPLES samples keep memory near 1 GB whatever the spp.
    per_pass = max(1, _PASS_SAMPLES // (resolution_px[0] * resolution_px[1]))
    image = np.zeros((resolution_px[1], resolution_px[0], 3))
    done = 0
    for k in range(-(-spp // per_pass)):
        n = min(per_pass, spp - done)
        pass_seed = (seed * 0x10001 + k) & 0xFFFFFFFF
        image += n * np.array(mi.render(loaded, spp=n, seed=pass_seed))
        done += n
    bitmap = mi.Bitmap((image / spp).astype(np.float32)).convert(
        mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True
    )
    stream = mi.MemoryStream()
    bitmap.write(stream, mi.Bitmap.FileFormat.PNG)
    target.write(bytes(stream.raw_buffer()))
    return Path(target.shown).absolute()


def _checked(
    leaf: str | os.PathLike[str],
    out: str | os.PathLike[str],
    spp: Any,
    resolution_px: Any,
    seed: Any,
    model: str | None,
) -> OutputFile:
    """:func:`render`'s arguments checked before anything starts; the PNG file."""
    _check_int("spp", spp, 1, 1 << 16)
    if len(resolution_px) != 2:
        raise bad_input(
            f"invalid resolution_px: {resolution_px!r} (allowed: (width, height))"
        )
    for name, value in zip(("width_px", "height_px"), resolution_px):
        _check_int(name, value, 8, 8192)
    _check_int("seed", seed, 0, (1 << 32) - 1)
    target = OutputFile("out", out, ".png")
    _leaf_props(leaf, model)  # checks the leaf before Mitsuba starts
    return target


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if (
        not isinstance(value, (int, np.integer))
        or isinstance(value, bool)
        or not (lo <= value <= hi)
    ):
        raise bad_input(
            f"invalid {name}: {value!r} (allowed: an integer in [{lo}, {hi}])"
        )


def error(self, message: str) -> Any:
    self.exit(2, f"{self.prog}: error: {message}\n")


def _resolution(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise argparse.ArgumentTypeError(
            f"invalid resolution: {text!r} (allowed: WIDTHxHEIGHT in pixels, e.g. 480x320)"
        )
    return int(parts[0]), int(parts[1])


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="phyllo render",
        description=(
            "Render a few leaves under a sun-like emitter (CIE D65, directional) and a "
            "dim sky with Mitsuba 3, the leaf being phyllo's BSDF (plugin "
            "phyllo_leaf): some leaflets front-lit (the camera sees reflectance), "
            "some back-lit (it sees transmittance). Writes a PNG (sRGB, atomically) "
            "and prints its path. Needs the mitsuba package: pip install "
            "'phyllo[mitsuba]'. SIGINT or SIGTERM: one line, exit code 130 or 143, no "
            "file written."
        ),
    )
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--preset", metavar="NAME", help="a preset (phyllo presets)")
    which.add_argument("--leaf", metavar="FILE", help="a leaf file (TOML or JSON)")
    p.add_argument(
        "--model",
        choices=("abmb", "abmu"),
        help="with --leaf: the model of a reference JSON sample file",
    )
    p.add_argument("--out", metavar="FILE.png", required=True, help="output PNG")
    p.add_argument(
        "--spp",
        type=int,
        default=16,
        metavar="N",
        help="samples per pixel, 1-65536 (default 16, a preview)",
    )
    p.add_argument(
        "--resolution",
        type=_resolution,
        default=(480, 320),
        metavar="WxH",
        help="image size in pixels, each 8-8192 (default 480x320)",
    )
    p.add_argument(
        "--variant",
        choices=VARIANTS,
        help="Mitsuba variant (default llvm_ad_spectral where a test render in it "
        "works, else scalar_spectral, which is much slower)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the sampler and of the leaf's walks, 0-4294967295 (default 0)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit code: 0, 2 for bad input (one line), 1
    without Mitsuba, 130 or 143 for SIGINT or SIGTERM (one line, no file)."""
    args = _parser().parse_args(argv)
    leaf = args.preset if args.preset is not None else Path(args.leaf)

    def run() -> int:
        if args.preset is not None:
            Leaf.preset(args.preset)  # phyllo's own message for a bad name
        _checked(leaf, args.out, args.spp, args.resolution, args.seed, args.model)
        variant, note = _variant(args.variant)
        if note is not None:
            print(f"phyllo render: {note}", file=sys.stderr)
        start = time.perf_counter()
        path = render(
            leaf,
            args.out,
            spp=args.spp,
            resolution_px=args.resolution,
            variant=variant,
            seed=args.seed,
            model=args.model,
        )
        width, height = args.resolution
        seconds = time.perf_counter() - start
        print(
            f"rendered {args.preset or args.leaf}: {width}x{height} px, {args.spp} "
            f"spp, {variant}, {seconds:.1f} s",
            file=sys.stderr,
        )
        print(path)
        return 0

    return run_command("phyllo render", run)


if __name__ == "__main__":
    sys.exit(main())
