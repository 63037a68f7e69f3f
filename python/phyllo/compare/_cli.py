"""``phyllo compare`` (``python -m phyllo.compare``): the command line of
:func:`phyllo.compare.compare`."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from phyllo._utils import ArgumentParser, OutputFile, run_command, write_files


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
            raise ValueError(
                f"invalid --limit: {args.limit} (allowed: an integer >= 1)"
            )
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

    return run_command("phyllo compare", run)
