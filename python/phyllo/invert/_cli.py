"""``phyllo invert`` (``python -m phyllo.invert``): the command line of
:func:`phyllo.invert.invert`."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._utils import (
    ArgumentParser,
    OutputFile,
    option_message,
    png_bytes,
    run_command,
    table_destination,
    write_files,
)
from phyllo.invert._params import MODELS
from phyllo.invert._result import summary_csv
from phyllo.measured import cli_message

#: The command line's names of :func:`invert`'s parameters, for its messages.
_OPTIONS = {
    "free": "--free",
    "fixed": "--fix",
    "wavelengths_nm": "--wavelengths",
    "bounds": "--bounds",
    "prior": "--prior",
    "start": "--start",
    "model": "--model",
    "side": "--side",
    "starts": "--starts",
    "noise_sd": "--noise-sd",
    "measured": "--measured",
    "grid": "--grid",
    "threads": "--threads",
    "incidence_deg": "--incidence",
    "incidence": "--incidence",
    "source": "--source",
    "weights": "--measured",
    "columns": "--columns",
    "percent": "--percent",
}


def _cli_message(message: str) -> str:
    """``message`` in one line, with the parameter it names as the option (and
    the measured reader's ``columns=``/``percent=True`` as ``--columns``/
    ``--percent``)."""
    return option_message(cli_message(message), _OPTIONS)


def _number(option: str, key: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise bad_input(
            f"invalid {option}: {key}={text!r} (allowed: a number)"
        ) from None
    if not np.isfinite(v):
        raise bad_input(f"invalid {option}: {key}={text!r} (allowed: a finite number)")
    return v


def _pairs(option: str, text: str | None, shape: str) -> dict[str, str]:
    """``KEY=VALUE,KEY=VALUE`` as a dict of texts."""
    out: dict[str, str] = {}
    if text is None:
        return out
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise bad_input(f"invalid {option}: {item!r} (allowed: {shape})")
        key = key.strip()
        if key in out:
            raise bad_input(f"invalid {option}: {key!r} given twice (allowed: once)")
        out[key] = value.strip()
    return out


def _fixed(text: str | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in _pairs("--fix", text, "KEY=VALUE,...").items():
        if k == "sieve" and v in ("true", "false"):
            out[k] = v == "true"
        else:
            out[k] = _number("--fix", k, v)
    return out


def _ranges(
    option: str, text: str | None, shape: str
) -> dict[str, tuple[float, float]]:
    out = {}
    for k, v in _pairs(option, text, shape).items():
        a, sep, b = v.partition(":")
        if not sep:
            raise bad_input(f"invalid {option}: {k}={v!r} (allowed: {shape})")
        out[k] = (_number(option, k, a), _number(option, k, b))
    return out


def _wavelengths(text: str | None) -> np.ndarray | None:
    """``400:2500:5`` (end included) or ``450,550,680``."""
    if text is None:
        return None
    bad = bad_input(
        f"invalid --wavelengths: {text!r} (allowed: START:STOP:STEP in nm, end "
        "included, or a comma-separated list)"
    )
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
            if not (s > 0 and b >= a):
                raise bad
            n = int(np.floor((b - a) / s + 1e-9)) + 1
            return a + s * np.arange(n)
        return np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise bad from None


def _measured(items: Sequence[str]) -> list[str]:
    """The measured inputs: files, every ``*.csv`` of a directory (sorted), or
    ``lopex:ID``."""
    out = []
    for item in items:
        if item.startswith("lopex:"):
            out.append(item)
        elif os.path.isdir(item):
            files = sorted(str(p) for p in Path(item).glob("*.csv"))
            if not files:
                raise bad_input(
                    f"invalid --measured: {item} (a directory without *.csv files)"
                )
            out.extend(files)
        elif os.path.isfile(item):
            out.append(item)
        else:
            raise bad_input(
                f"invalid --measured: {item} (no such file or directory; allowed: a "
                "CSV file, a directory of them, or lopex:ID)"
            )
    return out


def _start(text: str | None, model: str | None) -> Any:
    if text is None:
        return None
    if os.path.isfile(text):
        try:
            return _phyllo.Leaf.from_file(
                text, model=model if model in ("abmb", "abmu") else None
            )
        except OSError as e:
            raise bad_input(f"cannot read --start {text}: {e.strerror or e}") from None
    names = [p["name"] for p in _phyllo.presets()]
    if text in names:
        return _phyllo.Leaf.preset(text)
    raise bad_input(
        f"invalid --start: {text} (no such file; allowed: a leaf file or a preset: "
        f"{', '.join(names)})"
    )


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="phyllo invert",
        description=(
            "Fit a leaf's free parameters (per-area pigments, water, dry matter; "
            "optionally lobe exponents) to a measured reflectance and/or "
            "transmittance spectrum, with the exact solver as the forward model."
        ),
        epilog=(
            "Measured CSV: a wavelength_nm column and reflectance and/or "
            "transmittance columns (fractions), optionally weight and side "
            "(adaxial/abaxial per row: both faces of one leaf); # lines are "
            "comments. Header names are matched in any case, spaces and quotes "
            "stripped, with aliases wavelength, wl, lambda, wavelength (nm); r, "
            "refl; t, trans (other columns are ignored; two columns meaning one "
            "quantity are refused); the delimiter is the header's: comma, "
            "semicolon, tab or runs of whitespace; a decimal point. Output: JSON (an "
            "object per spectrum, an array of them for several, one per line with "
            "--format jsonl or an --out FILE.jsonl: leaf, free, values, "
            "uncertainty (one standard deviation), correlation, derived, rms, "
            "rms_sides, rms_bands, results (one per face), evaluations, seconds) or CSV (one spectrum: a row "
            "per wavelength, side,wavelength_nm,measured_reflectance,reflectance,"
            "measured_transmittance,transmittance, empty where not measured; several "
            "spectra: a row per spectrum), on stdout (unless --plot or --out-leaf "
            "is given; --out - prints it too) or to --out. Files are written "
            "atomically, only after every fit succeeded. Bad input: one line on "
            "stderr, exit code 2, nothing written."
        ),
    )
    p.add_argument(
        "--model",
        choices=MODELS,
        help="the model (default the --start leaf's; dorsiventral is phyllo's "
        "two-face extension of abmb)",
    )
    p.add_argument(
        "--measured",
        required=True,
        nargs="+",
        metavar="FILE|DIR|lopex:ID",
        help="measured spectra: CSV files, directories of them (every *.csv), or "
        "shipped LOPEX93 spectra lopex:0141-0142, lopex:lettuce, lopex:soybean, "
        "lopex:tomato, lopex:walnut; several are fitted in parallel",
    )
    p.add_argument(
        "--columns",
        metavar="KEY=COLUMN,...",
        help="the measured CSV files' own column names where the aliases do not "
        "find them: keys wl (wavelength_nm), R (reflectance), T (transmittance), "
        "weight, side, e.g. wl=Lambda,R=Refl; a name missing from a file is refused",
    )
    p.add_argument(
        "--percent",
        action="store_true",
        help="the measured CSV files' reflectance and transmittance are percent: "
        "divided by 100 (without it a value above 1.5 is refused as percent)",
    )
    p.add_argument(
        "--side",
        choices=("adaxial", "abaxial", "both"),
        help="the faces fitted: adaxial, abaxial, or both (one leaf fitted to both "
        "faces at once); default every face in the file (a file with a side column "
        "holds both: the layout phyllo spectrum writes); for a file of one face "
        "without a side column, the side that faced the light (default adaxial)",
    )
    p.add_argument(
        "--free",
        metavar="KEY,KEY",
        help="free parameters: keys, or default (chlorophyll_ab_ug_cm2, "
        "carotenoids_ug_cm2, water_cm, dry_matter_g_cm2 for abmb/abmu; "
        "chlorophyll_ug_cm2, carotenoids_ug_cm2 for abm97), or structure (the "
        "default and the lobe exponents, for leaves whose structure is unknown; "
        "slower)",
    )
    p.add_argument(
        "--fix",
        metavar="KEY=VALUE,...",
        help="values set on the start leaf: fit keys (water_cm=0.01) or leaf-file "
        "keys (cuticle_undulations=8)",
    )
    p.add_argument(
        "--start",
        metavar="FILE|PRESET",
        help="the start leaf: a leaf file or a preset (default soybean-0219 for "
        "abmb, corn-0141 for abmu, soybean-1997 for abm97)",
    )
    p.add_argument(
        "--bounds",
        metavar="KEY=LO:HI,...",
        help="bounds of free keys instead of the defaults (must hold the start)",
    )
    p.add_argument(
        "--prior",
        metavar="KEY=MEAN:SD,...",
        help="Gaussian priors of free keys",
    )
    p.add_argument(
        "--wavelengths",
        metavar="400:2500:5",
        help="fit only these measured wavelengths, nm (START:STOP:STEP, end "
        "included, or a list); default every measured wavelength",
    )
    p.add_argument(
        "--source",
        choices=("disk", "collimated"),
        help="the spectrophotometer's disk emitter (default) or a collimated beam",
    )
    p.add_argument(
        "--incidence",
        default="8",
        metavar="DEG",
        help="nominal angle of incidence, degrees (default 8)",
    )
    p.add_argument(
        "--grid", metavar="N", help="the exact solver's grid (default the model's)"
    )
    p.add_argument(
        "--starts",
        default="1",
        metavar="N",
        help="least-squares runs from the N best look-up-table candidates (default 1)",
    )
    p.add_argument(
        "--noise-sd",
        metavar="SD",
        help="the measurement's standard deviation, if known (default estimated from "
        "the residuals)",
    )
    p.add_argument(
        "--no-table",
        action="store_true",
        help="solve every leaf afresh instead of from the solver's table in optical "
        "depth (abm97, abmb; the table is within 3e-8 of it)",
    )
    p.add_argument("--seed", default="0", metavar="S", help="the look-up table's seed")
    p.add_argument("--threads", metavar="N", help="threads (default all cores)")
    p.add_argument(
        "--format",
        choices=("csv", "json", "jsonl"),
        default="json",
        help="json (default): one fit's JSON object, or an array of them for several "
        "spectra (JSON Lines where --out ends in .jsonl); jsonl: a fit's object per "
        "line; csv: a row per wavelength for one spectrum, a row per spectrum for "
        "several",
    )
    p.add_argument(
        "--out",
        metavar="FILE",
        help="output file; - for stdout (default stdout, unless --plot or "
        "--out-leaf is given)",
    )
    p.add_argument(
        "--out-leaf", metavar="FILE.toml", help="the fitted leaf file (one spectrum)"
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="measured, fitted and residuals (one spectrum)",
    )
    return p


def _int(option: str, text: str | None, low: int) -> int | None:
    if text is None:
        return None
    try:
        v = int(text)
    except ValueError:
        raise bad_input(
            f"invalid {option}: {text!r} (allowed: an integer >= {low})"
        ) from None
    if v < low:
        raise bad_input(f"invalid {option}: {v} (allowed: an integer >= {low})")
    return v


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.invert ARGS`` (``phyllo invert ARGS``); returns the exit
    status: 0, 2 for bad input (one line on stderr, nothing written), 1 if writing
    failed, 130 or 143 for SIGINT or SIGTERM (one line, nothing written)."""
    args = _parser().parse_args(argv)

    def run() -> int:
        from phyllo.invert import invert

        table_out, print_table = table_destination(
            args.out, args.out_leaf is not None or args.plot is not None
        )
        out = None if table_out is None else OutputFile("--out", table_out)
        leaf_out = (
            None if args.out_leaf is None else OutputFile("--out-leaf", args.out_leaf)
        )
        png = None if args.plot is None else OutputFile("--plot", args.plot, ".png")
        targets = [f for f in (out, leaf_out, png) if f is not None]
        if len({f.target for f in targets}) < len(targets):
            raise bad_input(
                "invalid --out-leaf: the same file as another output (allowed: "
                "separate files for --out, --out-leaf and --plot)"
            )
        measured = _measured(args.measured)
        many = len(measured) > 1
        if many and (leaf_out is not None or png is not None):
            option = "--out-leaf" if leaf_out is not None else "--plot"
            raise bad_input(
                f"invalid {option}: {len(measured)} spectra (allowed: with one "
                "measured spectrum)"
            )
        incidence = _number("--incidence", "incidence", args.incidence)
        fits = invert(
            measured if many else measured[0],
            model=args.model,
            side=args.side,
            free=args.free,
            fixed=_fixed(args.fix),
            start=_start(args.start, args.model),
            prior=_ranges("--prior", args.prior, "KEY=MEAN:SD,...") or None,
            wavelengths_nm=_wavelengths(args.wavelengths),
            bounds=_ranges("--bounds", args.bounds, "KEY=LO:HI,...") or None,
            source=args.source,
            incidence_deg=incidence,
            grid=_int("--grid", args.grid, 1),
            starts=_int("--starts", args.starts, 1),
            noise_sd=None
            if args.noise_sd is None
            else _number("--noise-sd", "noise-sd", args.noise_sd),
            seed=_int("--seed", args.seed, 0),
            threads=_int("--threads", args.threads, 1),
            table=not args.no_table,
            columns=args.columns,
            percent=args.percent,
        )
        fits = fits if many else [fits]
        lines = args.format == "jsonl" or (
            args.format == "json" and str(args.out or "").endswith(".jsonl")
        )
        if lines:
            text = "".join(f.to_text("json") for f in fits)
        elif args.format == "json":
            docs = [f.to_text("json").rstrip("\n") for f in fits]
            text = "[\n" + ",\n".join(docs) + "\n]\n" if many else docs[0] + "\n"
        elif many:
            text = summary_csv(fits)
        else:
            text = fits[0].to_text("csv")
        files = []
        if out is not None:
            files.append((out, text.encode()))
        if leaf_out is not None:
            files.append((leaf_out, fits[0].leaf_toml().encode()))
        if png is not None:
            files.append((png, png_bytes(fits[0].figure(offscreen=True))))
        write_files(files)
        if print_table:
            sys.stdout.write(text)
        if files:
            print(f"wrote {', '.join(f.shown for f, _ in files)}", file=sys.stderr)
        return 0

    return run_command("phyllo invert", run, _cli_message)
