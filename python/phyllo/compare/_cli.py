"""``phyllo compare`` (``python -m phyllo.compare``): the command line of
:func:`phyllo.compare.compare`."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from phyllo._errors import bad_input
from phyllo._utils import (
    ArgumentParser,
    OutputFile,
    option_message,
    run_command,
    write_files,
)
from phyllo.measured import cli_message


def _parser() -> ArgumentParser:
    from phyllo.invert import MODELS

    p = ArgumentParser(
        prog="phyllo compare",
        description=(
            "Fit every leaf of a folder of measured leaves (CSV files; both faces "
            "where the file has a side column) with phyllo's models and with PROSPECT-D "
            "(prosail.run_prospect), and print per-face fit RMS, the RMS of each "
            "face predicted from a fit of the other, and seconds per leaf: the "
            "median over leaves as a Markdown table."
        ),
        epilog=(
            "Per face: each face fitted on its own. Two-face: one leaf fitted to "
            "both faces (phyllo's models; PROSPECT-D has one spectrum for both). "
            "Predicted: the leaf fitted to one face, solved with the other toward "
            "the light. A leaf measured on one face gets its per-face fits only "
            "(- in the other columns). --out FILE.json writes every leaf's figures and the "
            "medians. Bad input: one line on stderr, exit code 2, nothing written."
        ),
    )
    p.add_argument(
        "--measured",
        required=True,
        metavar="DIR|FILE",
        help="a folder of measured CSV files (side,wavelength_nm,reflectance,"
        "transmittance for both faces; without side, one face), or one such file",
    )
    p.add_argument(
        "--columns",
        metavar="KEY=COLUMN,...",
        help="the files' own column names where the aliases do not find them: keys "
        "wl, R, T, weight, side (e.g. wl=Lambda,R=Refl), as phyllo invert --columns",
    )
    p.add_argument(
        "--percent",
        action="store_true",
        help="the files' reflectance and transmittance are percent: divided by 100",
    )
    p.add_argument(
        "--model",
        nargs="+",
        choices=MODELS,
        default=["abmb", "dorsiventral"],
        help="phyllo's models to fit (default abmb dorsiventral)",
    )
    p.add_argument(
        "--free",
        metavar="KEY,KEY",
        help="free parameters of phyllo's fits (default each model's; structure: "
        "with the lobe exponents)",
    )
    p.add_argument("--no-prospect", action="store_true", help="leave PROSPECT-D out")
    p.add_argument(
        "--limit", type=int, metavar="N", help="the first N leaves only (sorted)"
    )
    p.add_argument("--out", metavar="FILE.json", help="every leaf's figures as JSON")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.compare ARGS``; returns the exit status (0; 2 for bad
    input, one line on stderr and nothing written)."""
    args = _parser().parse_args(argv)

    def run() -> int:
        from phyllo.compare import compare, markdown, summary

        if args.limit is not None and args.limit < 1:
            raise bad_input(f"invalid --limit: {args.limit} (allowed: an integer >= 1)")
        out = None if args.out is None else OutputFile("--out", args.out, ".json")

        def progress(i: int, n: int, name: str) -> None:
            print(f"[{i + 1}/{n}] {name}", file=sys.stderr, flush=True)

        results = compare(
            args.measured,
            args.model,
            prospect=not args.no_prospect,
            free=args.free,
            limit=args.limit,
            progress=progress,
            columns=args.columns,
            percent=args.percent,
        )
        text = markdown(results)
        if out is not None:
            doc = {
                "summary": summary(results),
                "leaves": {r.name: r.rows for r in results},
            }
            write_files([(out, (json.dumps(doc, indent=1) + "\n").encode())])
        sys.stdout.write(text)
        return 0

    options = {"columns": "--columns", "percent": "--percent"}
    return run_command(
        "phyllo compare", run, lambda m: option_message(cli_message(m), options)
    )
