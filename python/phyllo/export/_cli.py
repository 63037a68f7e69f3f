"""``phyllo export`` (``python -m phyllo.export``): the command line of :func:`export`."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from typing import Any

from phyllo._errors import bad_input
from phyllo._utils import ArgumentParser, load_leaf, run_command
from phyllo.export._directory import WHAT, export


def parse_grid(field: str, text: str) -> list[float]:
    """``START:END:STEP`` (END included) or a comma-separated list, as ``phyllo
    spectrum --wavelengths`` reads it; ``ValueError`` naming ``field``."""

    def number(what: str, s: str) -> float:
        try:
            return float(s.strip())
        except ValueError:
            raise bad_input(f"invalid {what}: {s!r} (allowed: a number)") from None

    if ":" in text:
        parts = text.split(":")
        bad = f"invalid {field}: {text!r}"
        if len(parts) != 3:
            raise bad_input(f"{bad} (allowed: START:END:STEP, END included)")
        start, end, step = (
            number(f"{field} {k}", p) for k, p in zip(("START", "END", "STEP"), parts)
        )
        if not all(math.isfinite(x) for x in (start, end, step)):
            raise bad_input(f"{bad} (allowed: finite numbers)")
        if step <= 0:
            raise bad_input(f"{bad} (allowed: STEP > 0)")
        if end < start:
            raise bad_input(f"{bad} (allowed: END >= START)")
        n = math.floor((end - start) / step + 1e-9) + 1
        if n > 1_000_000:
            raise bad_input(f"{bad} (allowed: at most 1,000,000 values)")
        return [start + step * i for i in range(n)]
    return [number(field, p) for p in text.split(",")]


def _count(field: str) -> Any:
    def parse(s: str) -> int:
        try:
            n = int(s.strip())
        except ValueError:
            n = 0
        if n < 1:
            raise argparse.ArgumentTypeError(
                f"invalid {field}: {s} (allowed: an integer >= 1)"
            )
        return n

    return parse


def _seed(s: str) -> int:
    try:
        n = int(s.strip())
    except ValueError:
        n = -1
    if not 0 <= n < 2**64:
        raise argparse.ArgumentTypeError(
            f"invalid seed: {s} (allowed: an integer in [0, 2^64))"
        )
    return n


def _grid(field: str) -> Any:
    def parse(s: str) -> list[float]:
        try:
            return parse_grid(field, s)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


def error(self, message: str) -> Any:
    message = re.sub(r"^argument [^:]+: ", "", message)
    self.exit(2, f"phyllo export: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="phyllo export",
        description=(
            "Export a leaf for renderers without a phyllo plugin: its hemispherical "
            "reflectance and transmittance as pbrt-v4 spectrum files (for the "
            "diffusetransmission material) and as a CSV/JSON table, its sRGB albedo "
            "colours under D65, its tabulated BDF as a NumPy .npz, and glTF 2.0 "
            "materials (KHR_materials_diffuse_transmission) on a leaf quad. Files go "
            "into DIR, written atomically after every computation succeeded; "
            "index.json lists them."
        ),
        epilog=(
            "Files: NAME-{adaxial,abaxial}-{reflectance,transmittance}.spd, "
            "NAME-spectra.csv, NAME-spectra.json, NAME-pbrt.txt (spectra); "
            "NAME-colours.json (colours); NAME-bdf.npz (bdf); NAME.glb, "
            "NAME-materials.gltf (gltf); index.json. The spectra "
            "are directional-hemispherical, from the spectrophotometer's disk emitter "
            "at 8 degrees, solved by the exact estimator (milliseconds). Bad input: "
            "one line on stderr, exit code 2, no file written; SIGINT or SIGTERM: one "
            "line, exit code 130 or 143, no file written."
        ),
    )
    leaf = p.add_mutually_exclusive_group(required=True)
    leaf.add_argument(
        "--preset",
        metavar="NAME",
        help="a preset leaf (phyllo presets), e.g. soybean-1997",
    )
    leaf.add_argument(
        "--leaf",
        metavar="FILE",
        help="a leaf file: TOML with a `model` key, or a reference ABM-B/ABM-U JSON "
        "sample file with --model",
    )
    p.add_argument(
        "--model",
        choices=("abmb", "abmu"),
        help="the model of a JSON sample file given with --leaf: abmb (bifacial) or "
        "abmu (unifacial; the file's palisade ratio is ignored)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="output directory (created if missing)",
    )
    p.add_argument(
        "--name",
        help="prefix of the files (default the preset's name or the leaf file's stem)",
    )
    p.add_argument(
        "--wavelengths",
        metavar="NM",
        type=_grid("wavelengths"),
        help="wavelengths of the spectra and colours in nm: START:END:STEP (END "
        "included) or a list 450,550,680, increasing; default the model's grid "
        "(400:700:5 for abm97). Colours need 400-700 nm with gaps <= 20 nm.",
    )
    p.add_argument(
        "--what",
        metavar="LIST",
        default=",".join(WHAT),
        help="what to write, comma-separated: spectra, colours, bdf, gltf (default "
        "all)",
    )
    p.add_argument(
        "--bdf-wavelengths",
        metavar="NM",
        type=_grid("bdf-wavelengths"),
        help="wavelengths of the BDF table in nm, as --wavelengths (default "
        "phyllo.Bsdf's)",
    )
    p.add_argument(
        "--bdf-incidence",
        metavar="DEG",
        type=_grid("bdf-incidence"),
        help="angles of incidence of the BDF table, degrees from the normal of the "
        "light's side in [0, 90): START:END:STEP or a list (default phyllo.Bsdf's)",
    )
    p.add_argument(
        "--bdf-patches",
        metavar="THETAxPHI",
        default="18x36",
        help="exit patches of the BDF table: polar bands over both hemispheres x "
        "azimuth bins (default 18x36: ten-degree patches)",
    )
    p.add_argument(
        "--bdf-rays",
        metavar="N",
        type=_count("bdf-rays"),
        help="rays per side, incidence and wavelength of the BDF table (default "
        "phyllo.Bsdf's)",
    )
    p.add_argument(
        "--seed",
        type=_seed,
        default=0,
        metavar="S",
        help="seed of the BDF table's random streams: the same seed gives the same "
        "numbers on any number of threads (default 0)",
    )
    p.add_argument(
        "--threads",
        metavar="N",
        type=_count("threads"),
        help="worker threads (default all cores)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.export ARGS`` (``phyllo export ARGS``); returns the exit
    status: 0, 2 for bad input (one line on stderr), 1 if writing failed, 130 or
    143 for SIGINT or SIGTERM (one line; nothing written)."""
    args = _parser().parse_args(argv)

    def run() -> int:
        leaf, default_name = load_leaf(args.preset, args.leaf, args.model)
        index = export(
            leaf,
            args.out,
            name=args.name if args.name is not None else default_name,
            wavelengths_nm=args.wavelengths,
            what=args.what,
            bdf_wavelengths_nm=args.bdf_wavelengths,
            bdf_incidence_deg=args.bdf_incidence,
            bdf_patches=args.bdf_patches,
            bdf_rays=args.bdf_rays,
            seed=args.seed,
            threads=args.threads,
        )
        n = len(index["files"]) + 1
        print(f"wrote {n} files to {args.out} (index.json lists them)", file=sys.stderr)
        return 0

    return run_command("phyllo export", run)
