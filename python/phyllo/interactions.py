"""Interaction statistics (spec 3.3, the paper's Figure 8).

:func:`interactions` counts, for the spectrophotometer's rays (analog estimator), how
many interface visits (state transitions) each ray makes before it leaves the leaf or
is absorbed: a histogram per side and wavelength over ``0..max_events`` (rays with
more are counted together in ``overflow``), with the mean per ray and the shares of
rays reflected, transmitted and absorbed. The result is an :class:`Interactions`;
its JSON and CSV forms are those of ``phyllo interactions --format json|csv``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._result import Result
from phyllo._utils import checked, frozen, key

if TYPE_CHECKING:
    import numpy.typing as npt

    from phyllo._phyllo import Leaf

_FLOATS = (
    "wavelength_nm",
    "mean",
    "mean_se",
    "reflected",
    "reflected_se",
    "transmitted",
    "transmitted_se",
    "absorbed",
    "absorbed_se",
)
_INTS = ("overflow", "mode", "max_seen")


class Interactions(Result):
    """Histograms of interface visits per ray, one *row* per (side, wavelength).

    Arrays (read-only): ``counts`` (``(rows, max_events + 1)``, int64: rays with
    exactly 0, 1, ... visits; column 0 is always 0), ``overflow`` (rays with more
    than ``max_events``), ``mean`` and ``mean_se`` (visits per ray, over every ray),
    ``mode``, ``max_seen``, and the shares ``reflected``, ``transmitted``,
    ``absorbed`` with their ``*_se``; ``side`` (a tuple) and ``wavelength_nm`` label
    the rows. ``events`` is ``0..max_events`` and ``share`` is ``counts / rays``.
    :meth:`to_json`, :meth:`to_text`, :meth:`to_csv` and :meth:`save` give
    ``phyllo interactions``' JSON and CSV.
    """

    KIND = "interactions"
    WHAT = "interactions result"

    def __init__(
        self, leaf: Mapping[str, Any], instrument: Mapping[str, Any], **arrays: Any
    ):
        super().__init__(leaf, instrument)
        self.side: tuple[str, ...] = tuple(str(s) for s in arrays["side"])
        rows = len(self.side)
        self.counts = frozen(arrays["counts"], np.int64)
        if self.counts.ndim != 2 or self.counts.shape[0] != rows:
            raise bad_input(
                f"invalid counts: shape {self.counts.shape} (allowed: ({rows}, bins))"
            )
        for name in _FLOATS:
            a = frozen(arrays[name])
            if a.shape != (rows,):
                raise bad_input(f"invalid {name}: shape {a.shape} (allowed: ({rows},))")
            setattr(self, name, a)
        for name in _INTS:
            setattr(self, name, frozen(arrays[name], np.int64))

    counts: npt.NDArray[np.int64]
    overflow: npt.NDArray[np.int64]
    mode: npt.NDArray[np.int64]
    max_seen: npt.NDArray[np.int64]
    wavelength_nm: npt.NDArray[np.float64]
    mean: npt.NDArray[np.float64]
    mean_se: npt.NDArray[np.float64]
    reflected: npt.NDArray[np.float64]
    reflected_se: npt.NDArray[np.float64]
    transmitted: npt.NDArray[np.float64]
    transmitted_se: npt.NDArray[np.float64]
    absorbed: npt.NDArray[np.float64]
    absorbed_se: npt.NDArray[np.float64]

    @property
    def instrument(self) -> dict[str, Any]:
        """The instrument's settings: name, source, incidence_deg, rays, seed,
        estimator, max_events (a copy)."""
        return super().instrument

    @property
    def rays(self) -> int:
        """Rays per side and wavelength."""
        return int(self.instrument["rays"])

    @property
    def max_events(self) -> int:
        """The highest bin."""
        return self.counts.shape[1] - 1

    @property
    def events(self) -> npt.NDArray[np.int64]:
        """The bins: ``0, 1, ..., max_events`` interface visits."""
        return np.arange(self.counts.shape[1])

    @property
    def share(self) -> npt.NDArray[np.float64]:
        """``counts / rays``: the share of rays in each bin."""
        return self.counts / float(self.rays)

    def __len__(self) -> int:
        return len(self.side)

    def __repr__(self) -> str:
        return (
            f"<Interactions of {self._leaf.get('model', '?')} leaf: {len(self)} rows, "
            f"{self.rays} rays each, bins 0-{self.max_events}>"
        )

    def to_json(self) -> dict[str, Any]:
        """The object ``phyllo interactions --format json`` prints."""
        results = []
        for r in range(len(self)):
            results.append(
                {
                    "side": self.side[r],
                    "wavelength_nm": float(self.wavelength_nm[r]),
                    "rays": self.rays,
                    "counts": self.counts[r].tolist(),
                    "overflow": int(self.overflow[r]),
                    "mean": float(self.mean[r]),
                    "mean_se": float(self.mean_se[r]),
                    "mode": int(self.mode[r]),
                    "max_seen": int(self.max_seen[r]),
                    **{n: float(getattr(self, n)[r]) for n in _FLOATS[3:]},
                }
            )
        return {"leaf": self.leaf, "instrument": self.instrument, "results": results}

    @classmethod
    def from_json(cls, obj: Mapping[str, Any] | str) -> Interactions:
        """From the JSON object (or its text) of ``phyllo interactions --format
        json`` or :meth:`to_json`; ``ValueError`` if it is not one."""
        return super().from_json(obj)

    @classmethod
    def _from_object(cls, obj: Mapping[str, Any]) -> Interactions:
        leaf, instrument, results = cls._parts(obj, nonempty=True)
        if "rays" not in instrument:
            raise bad_input("invalid instrument: missing key 'rays'")
        arrays: dict[str, list[Any]] = {
            n: [] for n in ("side", "counts", *_FLOATS, *_INTS)
        }
        for k, r in enumerate(results):
            where = f"results[{k}]"
            r = checked(r, Mapping, where, "an object")
            arrays["side"].append(key(r, "side", where))
            counts = checked(key(r, "counts", where), list, f"{where}.counts", "a list")
            arrays["counts"].append([int(c) for c in counts])
            for n in _FLOATS:
                v = key(r, n, where)
                arrays[n].append(math.nan if v is None else float(v))
            for n in _INTS:
                arrays[n].append(int(key(r, n, where)))
        if len({len(c) for c in arrays["counts"]}) != 1:
            raise bad_input("invalid counts: rows of different lengths")
        return cls(leaf, instrument, **arrays)

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """The CSV of ``phyllo interactions``: one row per side and wavelength, the
        summary columns then ``n_0 ... n_<max>`` and ``n_over_<max>``. Returns the
        text; with ``path``, also writes it there as the CLI writes its ``--out``
        (:meth:`save`)."""
        return super().to_csv(path)

    def plot(self, path: str | os.PathLike[str] | None = None, ax: Any = None) -> Any:
        """Draw the paper's Figure 8: the share of rays against interactions per ray
        over every bin (log scale) and a zoom on the frequent ones, and, with several
        wavelengths, the mean against wavelength; with ``path`` (a ``.png``), also
        save it. See :func:`phyllo.plot.plot_interactions`; returns the Figure."""
        return super().plot(path, ax=ax)


def interactions(
    leaf: Leaf,
    side: str | None = None,
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    rays: int | None = None,
    max_events: int = 50,
    incidence_deg: float = 8.0,
    source: str | None = None,
    seed: int | None = None,
    threads: int | None = None,
) -> Interactions:
    """Histogram the interface visits per ray of the spectrophotometer's rays
    (spec 3.3; the paper's Figure 8 uses 10**4 rays and 0-50 interactions).

    Parameters
    ----------
    leaf
        The :class:`~phyllo.Leaf`.
    side
        ``"adaxial"`` (default), ``"abaxial"`` or ``"both"``.
    wavelengths_nm
        Wavelength(s), nm; default the model's grid.
    rays
        Rays per side and wavelength (default 10,000).
    max_events
        The highest bin (rays with more visits are counted in ``overflow``).
    incidence_deg, source
        The spectrophotometer's nominal angle of incidence (degrees, [0, 90)) and
        source (``"disk"``, the default, or ``"collimated"``).
    seed, threads
        As for :func:`phyllo.spectrum`.

    Returns
    -------
    Interactions
        One row per (side, wavelength).

    Raises
    ------
    ValueError
        For any bad value, with one line naming the field, the value and what is
        allowed.
    KeyboardInterrupt
        On Ctrl-C.
    """
    raw = _phyllo.measure_interactions(
        leaf,
        side=side,
        wavelengths_nm=wavelengths_nm,
        rays=rays,
        max_events=max_events,
        incidence_deg=incidence_deg,
        source=source,
        seed=seed,
        threads=threads,
    )
    leaf_d = raw.pop("leaf")
    inst = raw.pop("instrument")
    return Interactions(leaf_d, inst, **raw)
