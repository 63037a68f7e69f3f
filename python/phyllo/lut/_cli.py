"""``phyllo lut`` (``python -m phyllo.lut``): the command line of
:func:`phyllo.lut.lut`."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Sequence
from typing import Any

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._utils import ArgumentParser, load_leaf, option_message, run_command

#: The command line's names of :func:`phyllo.lut.lut`'s parameters.
_OPTIONS = {
    "vary": "--vary",
    "fixed": "--fix",
    "samples": "--samples",
    "sampler": "--sampler",
    "sides": "--side",
    "wavelengths_nm": "--wavelengths",
    "estimator": "--estimator",
    "seed": "--seed",
    "chunk": "--chunk",
    "scheduler": "--scheduler",
    "store": "--out",
    "model": "--model",
    "base": "--leaf",
}


def _cli_message(message: str) -> str:
    """``message`` in one line, with the parameter it names as the option."""
    return option_message(message, _OPTIONS)


def _number(option: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise bad_input(f"invalid {option}: {text!r} (allowed: a number)") from None


def _pairs(option: str, text: str) -> list[tuple[str, str]]:
    out = []
    for item in text.split(","):
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or not value.strip():
            raise bad_input(
                f"invalid {option}: {item!r} (allowed: KEY=VALUE, comma-separated)"
            )
        key = key.strip()
        if any(key == k for k, _ in out):
            raise bad_input(
                f"invalid {option}: {key} given twice (allowed: each key once)"
            )
        out.append((key, value.strip()))
    return out


def _vary(text: str) -> dict[str, Any]:
    """``KEY=LO:HI`` (a range) or ``KEY=V1|V2|...`` (values)."""
    out: dict[str, Any] = {}
    for key, value in _pairs("--vary", text):
        if ":" in value:
            lo, _, hi = value.partition(":")
            out[key] = (_number("--vary", lo), _number("--vary", hi))
        else:
            out[key] = [_number("--vary", v) for v in value.split("|")]
    return out


def _fixed(text: str | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in _pairs("--fix", text) if text else []:
        low = value.lower()
        if low in ("true", "false"):
            out[key] = low == "true"
        elif low == "none":
            out[key] = None
        else:
            out[key] = _number("--fix", value)
    return out


def _wavelengths(text: str | None) -> list[float] | None:
    if text is None:
        return None
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise bad_input(
                f"invalid --wavelengths: {text!r} (allowed: START:END:STEP or a "
                "comma-separated list, nm)"
            )
        a, b, s = (_number("--wavelengths", p) for p in parts)
        if s <= 0 or b < a:
            raise bad_input(
                f"invalid --wavelengths: {text!r} (allowed: START <= END, STEP > 0)"
            )
        n = int((b - a) / s + 1e-9)
        return [a + s * i for i in range(n + 1)]
    return [_number("--wavelengths", p) for p in text.split(",")]


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="phyllo lut",
        description=(
            "A look-up table of leaf spectra on Dask: SAMPLES leaves with the "
            "parameters of --vary drawn by --sampler, their reflectance and "
            "transmittance (exact estimator by default) written chunk by chunk into "
            "a Zarr store that xarray.open_zarr opens."
        ),
        epilog=(
            "Re-running the same command on an existing store computes only the "
            "chunks it lacks; a store made by another command is refused. Bad input "
            "(an unknown key, LO >= HI, a range beyond the model's, --samples <= 0, "
            "an unreachable --scheduler, another call's store): one line on stderr, "
            "exit code 2, no store made or changed. Prints the store's path and a "
            "one-line summary."
        ),
    )
    p.add_argument(
        "--model",
        choices=_phyllo.MODELS,
        help="the model (its first preset is the base leaf unless --leaf or --preset)",
    )
    leaf = p.add_mutually_exclusive_group()
    leaf.add_argument("--leaf", metavar="FILE", help="the base leaf: a TOML leaf file")
    leaf.add_argument("--preset", metavar="NAME", help="the base leaf: a preset")
    p.add_argument(
        "--vary",
        required=True,
        metavar="KEY=LO:HI,...",
        help="parameters varied: KEY=LO:HI (uniform) or KEY=V1|V2|... (values)",
    )
    p.add_argument("--fix", metavar="KEY=VALUE,...", help="parameters set on the base")
    p.add_argument(
        "--samples", default="1000", metavar="N", help="samples (default 1000)"
    )
    p.add_argument(
        "--sampler", default="sobol", choices=("sobol", "lhs", "random", "grid")
    )
    p.add_argument("--side", default="adaxial", choices=("adaxial", "abaxial", "both"))
    p.add_argument(
        "--wavelengths",
        metavar="START:END:STEP|LIST",
        help="nm; a range includes its end (default the model's grid)",
    )
    p.add_argument("--estimator", default="exact", choices=("exact", "analog"))
    p.add_argument(
        "--no-table",
        action="store_true",
        help="solve every leaf exactly instead of from the exact solver's "
        "optical-depth table",
    )
    p.add_argument("--seed", default="0", metavar="S", help="sampler seed (default 0)")
    p.add_argument(
        "--chunk", default="2000", metavar="N", help="samples per task (default 2000)"
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="a running Dask scheduler (default: a local cluster)",
    )
    p.add_argument(
        "--workers",
        metavar="N",
        help="the local cluster's worker threads (default one per core)",
    )
    p.add_argument("--out", required=True, metavar="STORE.zarr", help="the Zarr store")
    return p


def _int(option: str, text: str | None) -> int | None:
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise bad_input(f"invalid {option}: {text!r} (allowed: an integer)") from None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.lut ARGS`` (``phyllo lut ARGS``); returns the exit status:
    0, 2 for bad input (one line on stderr, no store made or changed), 1 for a
    failure to read or write, 130 or 143 for SIGINT or SIGTERM."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)

    def run() -> int:
        from phyllo._phyllo import Leaf
        from phyllo.lut import lut

        base = None
        if args.leaf is not None or args.preset is not None:
            base, _ = load_leaf(args.preset, args.leaf, None)
        elif args.model is None:
            raise bad_input(
                "invalid --model: none (allowed: --model, --leaf or --preset)"
            )
        workers = _int("--workers", args.workers)
        if workers is not None and workers < 1:
            raise bad_input(f"invalid --workers: {workers} (allowed: >= 1)")
        samples = _int("--samples", args.samples)
        ds = lut(
            args.model,
            vary=_vary(args.vary),
            fixed=_fixed(args.fix),
            base=base if isinstance(base, Leaf) else None,
            samples=samples,
            sampler=args.sampler,
            sides=args.side,
            wavelengths_nm=_wavelengths(args.wavelengths),
            estimator=args.estimator,
            seed=_int("--seed", args.seed),
            client=args.scheduler,
            store=args.out,
            chunk=_int("--chunk", args.chunk),
            table=not args.no_table,
            workers=workers,
            progress=True,
            command="phyllo lut " + " ".join(shlex.quote(a) for a in argv),
        )
        total = ds.sizes["sample"]
        nchunks = ds.sizes["chunk"]
        size = _size_mb(args.out)
        print(os.path.abspath(args.out))
        ns, nw = ds.sizes["side"], ds.sizes["wavelength_nm"]
        print(
            f"phyllo lut: {total} samples x {ns} side{'s' * (ns > 1)} x "
            f"{nw} wavelength{'s' * (nw > 1)} ({ds.attrs['model']}, "
            f"{ds.attrs['estimator']}): computed {ds.attrs['chunks_computed']} of "
            f"{nchunks} chunks in {ds.attrs['seconds']:.1f} s; {size:.1f} MB"
        )
        return 0

    return run_command("phyllo lut", run, _cli_message)


def _size_mb(path: str) -> float:
    if "://" in path:
        return float("nan")
    total = 0
    for root, _, files in os.walk(path):
        total += sum(os.path.getsize(os.path.join(root, f)) for f in files)
    return total / 1e6
