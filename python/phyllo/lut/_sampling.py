"""The samples of a look-up table: which leaf parameters vary and how, drawn by a
sampler keyed by the seed, and checked against the model's parameter table.

A varied parameter is one of

- a range ``(lo, hi)``: uniform in it, ``lo < hi``;
- a list of values ``[v1, v2, ...]``: each equally likely (the grid sampler takes
  every one);
- a frozen ``scipy.stats`` distribution (``scipy.stats.norm(0.004, 5e-4)``): its
  quantile function at the sampler's uniforms.

Every drawn value is checked against the model's table (``phyllo._phyllo.parameters``)
before any work, so that a distribution with tails beyond the model's range is
refused, as a range beyond it is.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input

#: The samplers: ``scipy.stats.qmc`` Sobol (scrambled) and Latin hypercube,
#: independent uniforms, or the full factorial grid.
SAMPLERS = ("sobol", "lhs", "random", "grid")


@dataclass(frozen=True)
class Varied:
    """One varied parameter: ``kind`` ``"range"`` (``spec`` = (lo, hi)), ``"values"``
    (``spec`` = the values) or ``"distribution"`` (``spec`` = the frozen
    distribution)."""

    key: str
    kind: str
    spec: Any

    def describe(self) -> Any:
        """A JSON-able description, the same for the same definition."""
        if self.kind == "distribution":
            d = self.spec
            name = getattr(getattr(d, "dist", None), "name", type(d).__name__)
            args = [float(a) for a in getattr(d, "args", ())]
            kwds = {k: float(v) for k, v in sorted(getattr(d, "kwds", {}).items())}
            return {"distribution": name, "args": args, "kwds": kwds}
        if self.kind == "range":
            return {"range": [float(self.spec[0]), float(self.spec[1])]}
        return {"values": [float(v) for v in self.spec]}

    def values_at(self, u: np.ndarray) -> np.ndarray:
        """The parameter's values at uniforms ``u`` in ``[0, 1)``."""
        if self.kind == "range":
            lo, hi = self.spec
            return lo + u * (hi - lo)
        if self.kind == "values":
            v = np.asarray(self.spec, dtype=np.float64)
            return v[np.minimum((u * len(v)).astype(np.int64), len(v) - 1)]
        return np.asarray(self.spec.ppf(u), dtype=np.float64)


def parameter_table(model: str) -> dict[str, Mapping[str, Any]]:
    """The model's parameters by key (unit and allowed range)."""
    try:
        rows = _phyllo.parameters(model)
    except ValueError:
        raise bad_input(
            f"invalid model: {model!r} (allowed: {', '.join(_phyllo.MODELS)})"
        ) from None
    return {r["key"]: r for r in rows}


def _allowed(row: Mapping[str, Any]) -> str:
    lo = "[" if row.get("min_inclusive", True) else "("
    hi = row.get("max")
    return f"{lo}{row['min']:g}, {'inf' if hi is None else format(hi, 'g')}]"


def check_value(row: Mapping[str, Any], value: float, what: str) -> None:
    """Refuse ``value`` outside the range of the parameter table's ``row``."""
    lo, hi = row["min"], row.get("max")
    ok = math.isfinite(value) and (
        value >= lo if row.get("min_inclusive", True) else value > lo
    )
    ok = ok and (hi is None or value <= hi)
    if not ok:
        unit = row.get("unit") or "-"
        raise bad_input(
            f"invalid {what}: {value:g} (allowed: {row['key']} in {_allowed(row)}, "
            f"{unit}, the model's range)"
        )


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise bad_input(f"invalid {what}: {value!r} (allowed: a number)")
    return float(value)


def parse_vary(
    model: str, vary: Mapping[str, Any], fixed: Mapping[str, Any]
) -> list[Varied]:
    """The varied parameters of ``vary``, in its order, each checked against the
    model's table; ``ValueError`` naming the key for an unknown key, ``lo >= hi``,
    a value outside the model's range, or a key both varied and fixed."""
    if not isinstance(vary, Mapping) or not vary:
        raise bad_input(
            f"invalid vary: {vary!r} (allowed: a mapping of at least one parameter "
            "to (lo, hi), [values] or a scipy.stats distribution)"
        )
    table = parameter_table(model)
    out = []
    for key, spec in vary.items():
        if key not in table:
            raise bad_input(
                f"invalid vary: unknown key {key!r} for {model} (allowed: one of "
                f"{', '.join(table)})"
            )
        if key in fixed:
            raise bad_input(
                f"invalid vary: {key} is also fixed (allowed: each key varied or "
                "fixed, not both)"
            )
        row = table[key]
        if hasattr(spec, "ppf") and hasattr(spec, "rvs"):
            out.append(Varied(key, "distribution", spec))
        elif isinstance(spec, tuple):
            if len(spec) != 2:
                raise bad_input(
                    f"invalid vary {key}: {spec!r} (allowed: a range (lo, hi))"
                )
            lo, hi = (_number(v, f"vary {key}") for v in spec)
            if not lo < hi:
                raise bad_input(
                    f"invalid vary {key}: ({lo:g}, {hi:g}) (allowed: lo < hi)"
                )
            check_value(row, lo, f"vary {key}")
            check_value(row, hi, f"vary {key}")
            out.append(Varied(key, "range", (lo, hi)))
        elif isinstance(spec, (list, np.ndarray)) and not isinstance(spec, str):
            values = [_number(v, f"vary {key}") for v in spec]
            if not values:
                raise bad_input(f"invalid vary {key}: [] (allowed: at least one value)")
            for v in values:
                check_value(row, v, f"vary {key}")
            out.append(Varied(key, "values", tuple(values)))
        else:
            raise bad_input(
                f"invalid vary {key}: {spec!r} (allowed: (lo, hi), [values] or a "
                "scipy.stats distribution)"
            )
    return out


def grid_shape(varied: Sequence[Varied], samples: int) -> list[int]:
    """The grid sampler's points per parameter: a list's values, and for a range or a
    distribution the same count each, so that the product is at most ``samples``
    (at least 2 each)."""
    fixed_count = math.prod(len(v.spec) for v in varied if v.kind == "values")
    free = [v for v in varied if v.kind != "values"]
    per = 2
    if free:
        per = max(2, math.floor((samples / fixed_count) ** (1 / len(free)) + 1e-9))
    return [len(v.spec) if v.kind == "values" else per for v in varied]


def uniforms(
    varied: Sequence[Varied], samples: int, sampler: str, seed: int
) -> np.ndarray:
    """``(n, len(varied))`` uniforms in ``[0, 1)`` from ``sampler`` keyed by ``seed``
    (``n = samples`` except for the grid, whose size :func:`grid_shape` gives)."""
    from scipy.stats import qmc

    d = len(varied)
    if sampler == "sobol":
        import warnings

        with warnings.catch_warnings():
            # Sobol's balance is best at powers of two; any count is allowed.
            warnings.simplefilter("ignore", UserWarning)
            return qmc.Sobol(d, scramble=True, seed=seed).random(samples)
    if sampler == "lhs":
        return qmc.LatinHypercube(d, seed=seed).random(samples)
    if sampler == "random":
        return np.random.default_rng(seed).random((samples, d))
    shape = grid_shape(varied, samples)
    axes = []
    for v, n in zip(varied, shape):
        if v.kind == "values":
            axes.append((np.arange(n) + 0.5) / n)
        elif v.kind == "range":
            axes.append(np.linspace(0.0, 1.0, n))
        else:
            axes.append((np.arange(n) + 0.5) / n)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def draw(
    model: str,
    varied: Sequence[Varied],
    samples: int,
    sampler: str,
    seed: int,
) -> dict[str, np.ndarray]:
    """Each varied parameter's values over the samples, every one checked against the
    model's table."""
    u = uniforms(varied, samples, sampler, seed)
    table = parameter_table(model)
    out = {}
    for j, v in enumerate(varied):
        x = v.values_at(u[:, j])
        if v.kind == "range":
            # The grid's last point and rounding stay inside the range.
            x = np.clip(x, v.spec[0], v.spec[1])
        bad = ~np.isfinite(x)
        row = table[v.key]
        lo, hi = row["min"], row.get("max")
        bad |= x < lo if row.get("min_inclusive", True) else x <= lo
        if hi is not None:
            bad |= x > hi
        if bad.any():
            check_value(row, float(x[np.argmax(bad)]), f"vary {v.key}")
        out[v.key] = x
    return out


def describe(varied: Sequence[Varied]) -> str:
    """The varied parameters' definitions as one JSON text."""
    return json.dumps({v.key: v.describe() for v in varied}, sort_keys=False)
