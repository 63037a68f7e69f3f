"""glTF 2.0 leaves: materials with ``KHR_materials_diffuse_transmission``.

The Khronos extension ``KHR_materials_diffuse_transmission`` is made for "thin
dielectric objects like leaves or paper": it replaces the core material's diffuse
BRDF by a mix of a Lambertian BRDF (colour ``baseColor``) and a Lambertian BTDF
(colour ``diffuseTransmissionColor``) in the proportion ``diffuseTransmission``,
under the core material's Fresnel-weighted specular layer (IOR 1.5)::

    f = fresnel_mix(ior 1.5, base = mix(diffuse_brdf(baseColor),
                                        diffuse_btdf(diffuseTransmissionColor),
                                        diffuseTransmission),
                    layer = specular_brdf(roughness^2))

:func:`materials` makes one such material per face of a leaf from phyllo's exact
hemispherical spectra (the spectrophotometer's disk emitter at 8 degrees, the
``exact`` estimator) and :func:`quad_glb` a demo ``.glb`` of a leaf quad that
wears them; :func:`export_gltf` writes both.

Colours
-------
Each spectrum's colour is its sRGB albedo under CIE D65: the spectrum interpolated
linearly (held constant beyond its ends) on 360-780 nm every 1 nm, integrated
against the CIE 1931 2-degree colour-matching functions times D65
(``colour.sd_to_XYZ``, colour-science), ``Y = 1`` for a perfect white diffuser,
then XYZ to linear sRGB (D65 is sRGB's white: no adaptation). glTF's colour
factors are linear, so the linear values are used (clipped to [0, 1]).

A material wraps the leaf seen from its own face's side:

* reflection: the leaf's reflectance with that face toward the light (``R``);
* transmission: what a viewer on that side sees of light from behind, which
  entered through the other face: the transmittance with the *other* face toward
  the light (``T``).

The specular layer reflects ``F0 = ((1.5 - 1)/(1.5 + 1))^2 = 0.04`` at normal
incidence and passes ``1 - F0`` to the diffuse mix; phyllo's ``R`` already holds
the leaf's surface reflection. So, per colour channel, the factors are chosen to
give back the leaf's albedos at normal incidence: the diffuse reflection
``(1 - d) base = (R - F0) / (1 - F0)`` and the transmission
``d trans = T / (1 - F0)``, with ``d = max(t) / (max(t) + max(r))`` over the
channels of those two right-hand sides ``r`` and ``t`` (which keeps both colours
in [0, 1] whenever ``max(r) + max(t) <= 1``; otherwise they are clipped, and the
material's ``extras`` say so). The ``extras`` also keep the plain sRGB colours of
``R`` and ``T`` (linear, encoded and hex).

The demo quad
-------------
glTF gives a primitive one material, and a ``doubleSided`` material shows the same
material on both faces. The two faces are therefore two primitives back to back in
one mesh, sharing their positions: the adaxial face (normal +Y, the leaf lying
flat, up) and the abaxial face (normal -Y, the opposite winding), each with
``doubleSided: false``. Rasterisers cull the back faces, so a viewer above sees the
adaxial material (including light from below through its diffuse transmission) and
a viewer below the abaxial one. A path tracer that ignores ``doubleSided: false``
would meet both coincident faces; for one use a single ``doubleSided`` quad with
one of the materials.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import struct
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._phyllo import Leaf, __version__
from phyllo._utils import (
    ArgumentParser,
    OutputFile,
    check_output_dir,
    load_leaf,
    run_command,
    write_files,
)
from phyllo.colours import OBSERVER, encode_srgb, linear_srgb, xyz
from phyllo.spectrophotometer import spectrum as measure_spectrum

EXTENSION = "KHR_materials_diffuse_transmission"

#: glTF's dielectric: IOR 1.5, so its specular layer reflects F0 at normal incidence.
IOR = 1.5
F0 = ((IOR - 1.0) / (IOR + 1.0)) ** 2

#: The faces: name -> (side toward the light for R, side toward the light for T).
FACES = {"adaxial": ("adaxial", "abaxial"), "abaxial": ("abaxial", "adaxial")}

#: Size of the demo quad, m (a leaf blade of 10 cm by 5 cm).
QUAD_SIZE_M = (0.10, 0.05)

#: The glTF component types and buffer targets used here.
_FLOAT, _UNSIGNED_SHORT = 5126, 5123
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


def srgb_linear(wavelength_nm: Any, values: Any) -> np.ndarray:
    """Linear sRGB (not clipped) of a reflectance or transmittance spectrum under
    D65 (:func:`phyllo.colours.xyz`, :func:`phyllo.colours.linear_srgb`); the
    spectrum must cover 400-700 nm (``ValueError`` otherwise)."""
    w = np.asarray(wavelength_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if w.ndim != 1 or v.shape != w.shape or len(w) < 2:
        raise bad_input(
            f"invalid spectrum for colours: shapes {w.shape}, {v.shape} (allowed: "
            "1-D, one value per wavelength, at least two)"
        )
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v))):
        raise bad_input("invalid spectrum for colours: not finite")
    if w.min() > 400.0 or w.max() < 700.0:
        raise bad_input(
            f"invalid spectrum for colours: {w.min():g}-{w.max():g} nm (allowed: a "
            "spectrum covering 400-700 nm)"
        )
    return linear_srgb(xyz(w, v))


def _encoded(linear: np.ndarray) -> dict[str, Any]:
    e = encode_srgb(linear)
    return {k: e[k] for k in ("srgb_linear", "srgb", "hex")}


def material_factors(
    reflectance_rgb: Sequence[float], transmittance_rgb: Sequence[float]
) -> dict[str, Any]:
    """glTF factors that give back linear-sRGB albedos ``R`` and ``T`` at normal
    incidence under glTF's specular layer (see the module's notes):
    ``{"base_color", "diffuse_transmission", "transmission_color", "clipped"}``."""
    r_rgb = np.asarray(reflectance_rgb, dtype=np.float64)
    t_rgb = np.asarray(transmittance_rgb, dtype=np.float64)
    r = np.clip((r_rgb - F0) / (1.0 - F0), 0.0, None)
    t = np.clip(t_rgb / (1.0 - F0), 0.0, None)
    total = r.max() + t.max()
    d = float(t.max() / total) if total > 0 else 0.0
    base = r / (1.0 - d) if d < 1.0 else np.zeros(3)
    trans = t / d if d > 0.0 else np.ones(3)
    clipped = bool(
        np.any(base > 1.0)
        or np.any(trans > 1.0)
        or np.any(r_rgb < F0)
        or np.any(t_rgb < 0.0)
    )
    return {
        "base_color": np.clip(base, 0.0, 1.0),
        "diffuse_transmission": d,
        "transmission_color": np.clip(trans, 0.0, 1.0),
        "clipped": clipped,
    }


def leaf_spectrum(leaf: Leaf) -> Any:
    """Both sides of ``leaf``'s hemispherical R and T on its model's default grid,
    by the exact estimator (the spectrophotometer's disk emitter at 8 degrees)."""
    return measure_spectrum(leaf, side="both", estimator="exact")


def materials(
    spectrum: Any, *, name: str = "leaf", roughness: float = 0.5
) -> list[dict[str, Any]]:
    """The two glTF materials (adaxial face, abaxial face) of a leaf from its
    ``spectrum`` (a :class:`phyllo.Spectrum` of both sides covering 400-700 nm).

    ``roughness`` is the glTF roughness of the cuticle's specular reflection, in
    [0, 1] (default 0.5: a moderately glossy leaf)."""
    if not (isinstance(roughness, (int, float)) and 0.0 <= roughness <= 1.0):
        raise bad_input(
            f"invalid roughness: {roughness!r} (allowed: a number in [0, 1])"
        )
    missing = [s for s in ("adaxial", "abaxial") if s not in spectrum.sides]
    if missing:
        raise bad_input(
            f"invalid spectrum: no {' or '.join(missing)} side (allowed: a spectrum of "
            'both sides, side="both")'
        )
    out = []
    for face, (r_side, t_side) in FACES.items():
        rs, ts = spectrum[r_side], spectrum[t_side]
        r_lin = srgb_linear(rs.wavelength_nm, rs.reflectance)
        t_lin = srgb_linear(ts.wavelength_nm, ts.transmittance)
        f = material_factors(r_lin, t_lin)
        out.append(
            {
                "name": f"{name}-{face}",
                "pbrMetallicRoughness": {
                    "baseColorFactor": [*_rounded(f["base_color"]), 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": float(roughness),
                },
                "doubleSided": False,
                "extensions": {
                    EXTENSION: {
                        "diffuseTransmissionFactor": round(
                            f["diffuse_transmission"], 6
                        ),
                        "diffuseTransmissionColorFactor": _rounded(
                            f["transmission_color"]
                        ),
                    }
                },
                "extras": {
                    "phyllo": {
                        "face": face,
                        "reflectance": {
                            "spectrum": f"{r_side} side toward the light, hemispherical"
                            " reflectance",
                            **_encoded(r_lin),
                        },
                        "transmittance": {
                            "spectrum": f"{t_side} side toward the light (light from "
                            "behind this face), hemispherical transmittance",
                            **_encoded(t_lin),
                        },
                        "clipped": f["clipped"],
                        "method": (
                            f"sRGB albedos under CIE D65 ({OBSERVER}); factors give "
                            f"back R and T at normal incidence under glTF's specular "
                            f"layer (F0 = {F0:g}): (1 - d) base = (R - F0)/(1 - F0), "
                            "d trans = T/(1 - F0)"
                        ),
                        "leaf": spectrum.leaf,
                        "instrument": spectrum.instrument,
                        "phyllo_version": __version__,
                    }
                },
            }
        )
    return out


def _rounded(a: Any) -> list[float]:
    """Colour factors to 6 decimals (the 8-bit quantum is 0.004), within [0, 1]."""
    return [min(1.0, max(0.0, round(float(x), 6))) for x in a]


def _asset() -> dict[str, Any]:
    return {"version": "2.0", "generator": f"phyllo {__version__}"}


def materials_gltf(mats: Sequence[Mapping[str, Any]]) -> bytes:
    """A glTF JSON document holding only the materials (to merge into an asset)."""
    doc = {"asset": _asset(), "extensionsUsed": [EXTENSION], "materials": list(mats)}
    return (json.dumps(doc, indent=1) + "\n").encode()


def quad_glb(
    mats: Sequence[Mapping[str, Any]],
    *,
    size_m: tuple[float, float] = QUAD_SIZE_M,
    name: str = "leaf",
) -> bytes:
    """A binary glTF (GLB) of a flat leaf quad (``size_m``: x by z, in metres,
    centred on the origin, +Y up) wearing ``mats[0]`` on its adaxial face (normal
    +Y) and ``mats[1]`` on its abaxial face (normal -Y): two primitives back to
    back (see the module's notes)."""
    a, b = 0.5 * float(size_m[0]), 0.5 * float(size_m[1])
    positions = np.array(
        [[-a, 0, -b], [a, 0, -b], [a, 0, b], [-a, 0, b]], dtype=np.float32
    )
    up = np.tile(np.array([0, 1, 0], dtype=np.float32), (4, 1))
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float32)
    # Counter-clockwise seen from +Y (glTF's front faces), and the reverse.
    front = np.array([0, 3, 2, 0, 2, 1], dtype=np.uint16)
    back = front.reshape(2, 3)[:, ::-1].ravel().copy()
    blocks = [
        (positions, _ARRAY_BUFFER, "VEC3"),
        (up, _ARRAY_BUFFER, "VEC3"),
        (-up, _ARRAY_BUFFER, "VEC3"),
        (uv, _ARRAY_BUFFER, "VEC2"),
        (front, _ELEMENT_ARRAY_BUFFER, "SCALAR"),
        (back, _ELEMENT_ARRAY_BUFFER, "SCALAR"),
    ]
    binary = bytearray()
    views, accessors = [], []
    for data, target, kind in blocks:
        raw = data.tobytes()
        views.append(
            {
                "buffer": 0,
                "byteOffset": len(binary),
                "byteLength": len(raw),
                "target": target,
            }
        )
        binary += raw + b"\0" * (-len(raw) % 4)
        acc: dict[str, Any] = {
            "bufferView": len(views) - 1,
            "componentType": _UNSIGNED_SHORT if data.dtype == np.uint16 else _FLOAT,
            "count": int(data.shape[0]),
            "type": kind,
        }
        if data is positions:
            acc["min"] = [float(x) for x in positions.min(axis=0)]
            acc["max"] = [float(x) for x in positions.max(axis=0)]
        accessors.append(acc)
    doc = {
        "asset": _asset(),
        "extensionsUsed": [EXTENSION],
        "scene": 0,
        "scenes": [{"name": name, "nodes": [0]}],
        "nodes": [{"name": name, "mesh": 0}],
        "meshes": [
            {
                "name": f"{name}-quad",
                "primitives": [
                    {
                        "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 3},
                        "indices": 4,
                        "material": 0,
                    },
                    {
                        "attributes": {"POSITION": 0, "NORMAL": 2, "TEXCOORD_0": 3},
                        "indices": 5,
                        "material": 1,
                    },
                ],
            }
        ],
        "materials": list(mats),
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    length = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, length),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(binary), b"BIN\0"),
            bytes(binary),
        ]
    )


def gltf_files(
    leaf: Leaf,
    *,
    name: str = "leaf",
    spectrum: Any = None,
    roughness: float = 0.5,
) -> dict[str, tuple[bytes, str]]:
    """The files of a leaf's glTF export, not yet written: ``{file name: (bytes,
    description)}`` for ``NAME.glb`` (the demo quad) and ``NAME-materials.gltf``
    (the two materials alone). ``spectrum`` (both sides, covering 400-700 nm)
    saves measuring the leaf again."""
    if spectrum is None:
        spectrum = leaf_spectrum(leaf)
    mats = materials(spectrum, name=name, roughness=roughness)
    return {
        f"{name}.glb": (
            quad_glb(mats, name=name),
            (
                "glTF 2.0 binary: a leaf quad with the adaxial and abaxial materials "
                f"({EXTENSION})"
            ),
        ),
        f"{name}-materials.gltf": (
            materials_gltf(mats),
            f"glTF 2.0 JSON: the two {EXTENSION} materials, adaxial and abaxial face",
        ),
    }


_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")


def export_gltf(
    leaf: Leaf,
    out: str | os.PathLike[str],
    *,
    name: str | None = None,
    roughness: float = 0.5,
) -> list[str]:
    """Write a leaf's glTF files and return their paths.

    ``out`` ending in ``.glb`` is the demo quad's file alone; anything else is a
    directory (created if missing, in an existing one) that gets ``NAME.glb`` and
    ``NAME-materials.gltf`` (``name`` default ``"leaf"``, or the ``.glb``'s stem).
    Files are written atomically after everything was computed; ``ValueError`` in
    one line for a bad argument (nothing written).
    """
    p = Path(out)
    single = p.suffix.lower() == ".glb"
    if name is None:
        name = p.stem if single else "leaf"
    if not _NAME.fullmatch(name):
        raise bad_input(
            f"invalid name: {name!r} (allowed: letters, digits, '.', '_' and '-', not "
            "starting with '.' or '-')"
        )
    if single:
        target = OutputFile("output", p, ".glb")
    else:
        check_output_dir("output directory", p)
    files = gltf_files(leaf, name=name, roughness=roughness)
    if single:
        target.write(files[f"{name}.glb"][0])
        return [str(p)]
    p.mkdir(exist_ok=True)
    outputs = [(OutputFile("output", p / f), data) for f, (data, _) in files.items()]
    write_files(outputs)
    return [o.shown for o, _ in outputs]


# --- the command line -------------------------------------------------------------


def error(self, message: str) -> Any:
    message = re.sub(r"^argument [^:]+: ", "", message)
    self.exit(2, f"phyllo gltf: {' '.join(message.split())}\n")


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="phyllo gltf",
        description=(
            f"glTF 2.0 leaf materials ({EXTENSION}): sRGB base and transmission "
            "colours under D65 from the leaf's exact hemispherical spectra, one "
            "material per face, and a demo .glb of a leaf quad wearing them."
        ),
        epilog=(
            "OUT ending in .glb: that file alone; otherwise a directory that gets "
            "NAME.glb and NAME-materials.gltf. Files are written atomically. Bad "
            "input: one line on stderr, exit code 2, no file written."
        ),
    )
    leaf = p.add_mutually_exclusive_group(required=True)
    leaf.add_argument("--preset", metavar="NAME", help="a preset leaf (phyllo presets)")
    leaf.add_argument(
        "--leaf",
        metavar="FILE",
        help="a leaf file: TOML with a `model` key, or a reference ABM-B/ABM-U JSON "
        "sample file with --model",
    )
    p.add_argument("--model", choices=("abmb", "abmu"), help="the model of a JSON file")
    p.add_argument("--out", required=True, metavar="DIR|FILE.glb", help="output")
    p.add_argument("--name", help="prefix of the files and materials")
    p.add_argument(
        "--roughness",
        type=float,
        default=0.5,
        help="glTF roughness of the leaf's specular reflection, [0, 1] (default 0.5)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.gltf ARGS``: 0, 2 for bad input (one line on stderr,
    nothing written), 1 if writing failed, 130 or 143 for SIGINT or SIGTERM."""
    args = _parser().parse_args(argv)

    def run() -> int:
        leaf, default = load_leaf(args.preset, args.leaf, args.model)
        out = Path(args.out)
        name = args.name or (out.stem if out.suffix.lower() == ".glb" else default)
        if not math.isfinite(args.roughness):
            raise bad_input(f"invalid roughness: {args.roughness} (allowed: [0, 1])")
        written = export_gltf(leaf, out, name=name, roughness=args.roughness)
        print(f"wrote {', '.join(written)}", file=sys.stderr)
        return 0

    return run_command("phyllo gltf", run)


__all__ = [
    "EXTENSION",
    "F0",
    "FACES",
    "export_gltf",
    "gltf_files",
    "leaf_spectrum",
    "main",
    "material_factors",
    "materials",
    "materials_gltf",
    "quad_glb",
    "srgb_linear",
]

if __name__ == "__main__":
    sys.exit(main())
