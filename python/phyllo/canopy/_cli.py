"""``phyllo canopy`` (``python -m phyllo.canopy``): the command line of
:func:`phyllo.canopy.sail`."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import Any

from phyllo._errors import bad_input
from phyllo._utils import (
    ArgumentParser,
    OutputFile,
    load_leaf,
    option_message,
    png_bytes,
    run_command,
    table_destination,
    write_files,
)
from phyllo.canopy._inputs import LEAF_SIDES
from phyllo.canopy._result import canopy_figure
from phyllo.canopy._sail import sail

#: The command line's names of :func:`sail`'s parameters, for its error messages.
_OPTIONS = {
    "lai": "--lai",
    "lidfa, lidfb": "--lidfa, --lidfb",
    "lidfa": "--lidfa",
    "lidfb": "--lidfb",
    "typelidf": "--typelidf",
    "hspot": "--hspot",
    "tts": "--sun-zenith",
    "tto": "--view-zenith",
    "psi": "--relative-azimuth",
    "factor": "--factor",
    "leaf_sides": "--leaf-sides",
    "soil": "--soil",
    "sensor": "--bands",
    "bands": "--band-names",
}


def _cli_message(message: str) -> str:
    """``message`` in one line, with the parameter it names as the option."""
    return option_message(message, _OPTIONS)


def error(self, message: str) -> Any:
    message = re.sub(r"^argument [^:]+: ", "", message)
    self.exit(2, f"phyllo canopy: {' '.join(message.split())}\n")


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="phyllo canopy",
        description=(
            "Canopy reflectance of a phyllo leaf through 4SAIL (prosail.run_sail): "
            "the leaf's hemispherical R and T (exact estimator) on 4SAIL's 400-2500 "
            "nm grid every 1 nm (400-700 nm for abm97 leaves), the canopy's "
            "reflectance factor(s), and optionally a sensor's band values."
        ),
        epilog=(
            "Output: CSV (one row per wavelength: wavelength_nm, the factors, "
            "leaf_reflectance, leaf_transmittance, soil_reflectance; with --bands one "
            "row per band instead) or JSON (leaf, instrument, canopy_parameters, "
            "leaf_spectrum as handed to 4SAIL, soil_spectrum, canopy, bands) on "
            "stdout or to --out. Files are written atomically, only after every "
            "computation succeeded. Bad input: one line on stderr, exit code 2, no "
            "file written; SIGINT or SIGTERM: one line, exit code 130 or 143, no file "
            "written."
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
    p.add_argument(
        "--model",
        choices=("abmb", "abmu"),
        help="the model of a JSON sample file given with --leaf",
    )
    p.add_argument(
        "--lai", required=True, metavar="LAI", help="leaf area index, m^2/m^2, >= 0"
    )
    p.add_argument(
        "--lidfa",
        default="57",
        metavar="A",
        help="leaf angle distribution parameter a: with --typelidf 2 the mean leaf "
        "angle in degrees [0, 90] (default 57, nearly spherical)",
    )
    p.add_argument(
        "--lidfb",
        default="0",
        metavar="B",
        help="parameter b of --typelidf 1 (Verhoef's bimodal; |a| + |b| <= 1; "
        "default 0)",
    )
    p.add_argument(
        "--typelidf",
        default="2",
        choices=("1", "2"),
        help="leaf angle distribution: 2 Campbell's ellipsoidal (default), 1 "
        "Verhoef's bimodal",
    )
    p.add_argument(
        "--hspot",
        default="0.01",
        metavar="H",
        help="hot-spot parameter, leaf size / canopy height, >= 0 (default 0.01)",
    )
    p.add_argument(
        "--sun-zenith",
        default="30",
        metavar="DEG",
        help="sun zenith angle, degrees in [0, 90) (default 30)",
    )
    p.add_argument(
        "--view-zenith",
        default="0",
        metavar="DEG",
        help="view zenith angle, degrees in [0, 90) (default 0)",
    )
    p.add_argument(
        "--relative-azimuth",
        default="0",
        metavar="DEG",
        help="relative azimuth of view and sun, degrees in [0, 360] (default 0)",
    )
    p.add_argument(
        "--soil",
        default="dry",
        metavar="dry|wet|FILE",
        help="soil: dry (prosail's spectrum 1, rsoil=1 psoil=1; default), wet (its "
        "spectrum 2, psoil=0), or a CSV file of wavelength_nm,reflectance rows",
    )
    p.add_argument(
        "--factor",
        default="SDR",
        metavar="LIST",
        help="reflectance factor(s), comma-separated: SDR (bidirectional; default), "
        "BHR, DHR, HDR",
    )
    p.add_argument(
        "--leaf-sides",
        default="adaxial",
        choices=LEAF_SIDES,
        help="the leaf measurement 4SAIL gets for both faces: adaxial (face toward "
        "the light; default), abaxial, or the mean of the two",
    )
    p.add_argument(
        "--bands",
        metavar="SENSOR",
        help="band values for a sensor: sentinel2a, sentinel2b, landsat8, landsat9, "
        "modis, modis-aqua",
    )
    p.add_argument(
        "--band-names",
        metavar="LIST",
        help="only these bands of --bands, comma-separated (e.g. B2,B3,B4 for a leaf "
        "covering 400-700 nm)",
    )
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    p.add_argument(
        "--out",
        metavar="FILE",
        help="output file; - for stdout (default stdout, unless --plot is given)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="also draw the spectrum there")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.canopy ARGS`` (``phyllo canopy ARGS``); returns the exit
    status: 0, 2 for bad input (one line on stderr, nothing written), 1 if writing
    failed, 130 or 143 for SIGINT or SIGTERM (one line, nothing written)."""
    args = _parser().parse_args(argv)

    def run() -> int:
        table_out, print_table = table_destination(args.out, args.plot is not None)
        out = None if table_out is None else OutputFile("--out", table_out)
        png = None if args.plot is None else OutputFile("--plot", args.plot, ".png")
        if out is not None and png is not None and out.target == png.target:
            raise bad_input(
                f"invalid --plot: {png.shown} (the same file as --out; allowed: "
                "another file)"
            )
        if args.band_names is not None and args.bands is None:
            raise bad_input("invalid --band-names: it needs --bands SENSOR")
        leaf, name = load_leaf(args.preset, args.leaf, args.model)
        canopy = sail(
            leaf,
            lai=args.lai,
            lidfa=args.lidfa,
            lidfb=args.lidfb,
            typelidf=int(args.typelidf),
            hspot=args.hspot,
            tts=args.sun_zenith,
            tto=args.view_zenith,
            psi=args.relative_azimuth,
            soil=args.soil,
            factor=args.factor,
            leaf_sides=args.leaf_sides,
            label=name,
        )
        bands = None
        if args.bands is not None:
            bands = canopy.bands(args.bands, names=args.band_names)
        if args.format == "json":
            text = canopy.to_text("json", bands)
        elif bands is not None:
            text = bands.to_csv()
        else:
            text = canopy.to_csv()
        files = []
        if out is not None:
            files.append((out, text.encode()))
        if png is not None:
            files.append((png, png_bytes(canopy_figure(canopy, bands, offscreen=True))))
        write_files(files)
        if print_table:
            sys.stdout.write(text)
        if files:
            print(f"wrote {', '.join(f.shown for f, _ in files)}", file=sys.stderr)
        return 0

    return run_command("phyllo canopy", run, _cli_message)
