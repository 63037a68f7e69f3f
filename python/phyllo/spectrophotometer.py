"""The virtual spectrophotometer with an integrating sphere (spec 3.1, paper section 4).

:func:`spectrum` measures directional-hemispherical reflectance and transmittance of a
leaf with the analog estimator; the result is a :class:`Spectrum`, one
:class:`SideSpectrum` per side of the leaf facing the light. Its JSON and CSV forms
are those of ``phyllo spectrum --format json|csv``.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo import _phyllo

if TYPE_CHECKING:
    import numpy.typing as npt
    import pandas

    from phyllo._phyllo import Leaf

#: The sides a leaf can face the light with.
SIDES = ("adaxial", "abaxial")

#: The columns of :meth:`Spectrum.to_csv` (and of ``phyllo spectrum``'s CSV).
CSV_COLUMNS = (
    "side",
    "wavelength_nm",
    "reflectance",
    "reflectance_se",
    "transmittance",
    "transmittance_se",
    "absorptance",
)

_ARRAYS = (
    "wavelength_nm",
    "reflectance",
    "reflectance_se",
    "transmittance",
    "transmittance_se",
    "absorptance",
    "absorptance_se",
)


def _frozen(values: Any, name: str) -> np.ndarray:
    a = np.array(values, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"invalid {name}: an array of shape {a.shape} (allowed: 1-D)")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class SideSpectrum:
    """Reflectance, transmittance and absorptance for one side facing the light.

    Every array is read-only float64 of one length, indexed by wavelength; the
    fractions are dimensionless (0-1), ``*_se`` their standard errors.
    """

    #: ``"adaxial"`` (the face up, toward the light) or ``"abaxial"`` (the back).
    side: str
    #: Wavelengths, nm.
    wavelength_nm: npt.NDArray[np.float64]
    #: Directional-hemispherical reflectance.
    reflectance: npt.NDArray[np.float64]
    #: Standard error of the reflectance.
    reflectance_se: npt.NDArray[np.float64]
    #: Directional-hemispherical transmittance.
    transmittance: npt.NDArray[np.float64]
    #: Standard error of the transmittance.
    transmittance_se: npt.NDArray[np.float64]
    #: Absorptance, ``1 - reflectance - transmittance``.
    absorptance: npt.NDArray[np.float64]
    #: Standard error of the absorptance.
    absorptance_se: npt.NDArray[np.float64]
    #: Rays behind each value (with adaptive precision they differ by wavelength);
    #: ``None`` when unknown.
    rays: npt.NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise ValueError(
                f"invalid side: {self.side!r} (allowed: adaxial or abaxial)"
            )
        n = None
        for name in _ARRAYS:
            a = _frozen(getattr(self, name), name)
            object.__setattr__(self, name, a)
            if n is None:
                n = len(a)
            elif len(a) != n:
                raise ValueError(
                    f"invalid {name}: {len(a)} values (allowed: {n}, one per wavelength)"
                )
        if self.rays is not None:
            r = np.array(self.rays, dtype=np.int64)
            if r.shape != (n,):
                raise ValueError(
                    f"invalid rays: shape {r.shape} (allowed: ({n},), one per wavelength)"
                )
            r.flags.writeable = False
            object.__setattr__(self, "rays", r)

    def __len__(self) -> int:
        return len(self.wavelength_nm)

    def __repr__(self) -> str:
        w = self.wavelength_nm
        span = f"{w[0]:g}-{w[-1]:g} nm" if len(w) else "no wavelengths"
        return f"<SideSpectrum {self.side}: {len(w)} wavelengths, {span}>"


class Spectrum:
    """A spectrophotometer measurement: one :class:`SideSpectrum` per side.

    Index it by side (``spec["adaxial"]``), iterate over its sides, or export it:
    :meth:`to_json` (the CLI's JSON object), :meth:`to_csv`, :meth:`to_pandas`,
    :meth:`plot`. ``leaf`` and ``instrument`` are the dicts of the JSON form.
    """

    def __init__(
        self,
        leaf: Mapping[str, Any],
        instrument: Mapping[str, Any],
        sides: Sequence[SideSpectrum],
    ) -> None:
        self._leaf = dict(leaf)
        self._instrument = dict(instrument)
        self._sides = {s.side: s for s in sides}
        if len(self._sides) != len(sides):
            raise ValueError(
                "invalid results: a side appears twice (allowed: each once)"
            )

    @classmethod
    def from_json(cls, obj: Mapping[str, Any] | str) -> Spectrum:
        """A spectrum from the JSON object (or its text) of ``phyllo spectrum --format
        json`` or :meth:`to_json`; ``ValueError`` if it is not one.

        That form has no absorptance standard error; it is rebuilt from the rays as
        ``sqrt(a (1 - a) / (rays - 1))`` (the analog estimator's), or NaN without them.
        """
        if isinstance(obj, str):
            try:
                obj = json.loads(obj)
            except json.JSONDecodeError as e:
                raise ValueError(f"not JSON: {e}") from None
        obj = _checked(obj, Mapping, "spectrum", "a JSON object")
        leaf = _checked(_key(obj, "leaf", "spectrum"), Mapping, "leaf", "an object")
        instrument = _checked(
            _key(obj, "instrument", "spectrum"), Mapping, "instrument", "an object"
        )
        results = _checked(_key(obj, "results", "spectrum"), list, "results", "a list")
        rays = instrument.get("rays")
        sides = []
        for i, r in enumerate(results):
            where = f"results[{i}]"
            r = _checked(r, Mapping, where, "an object")
            fields: dict[str, Any] = {"side": _key(r, "side", where)}
            for name in _ARRAYS[:-1]:
                fields[name] = _numbers(_key(r, name, where), f"{where}.{name}")
            if "rays" in r:
                fields["rays"] = [int(x) for x in _numbers(r["rays"], f"{where}.rays")]
            if "absorptance_se" in r:
                fields["absorptance_se"] = _numbers(
                    r["absorptance_se"], f"{where}.absorptance_se"
                )
            else:
                a = np.asarray(fields["absorptance"], dtype=np.float64)
                if isinstance(rays, int) and rays >= 1:
                    fields["absorptance_se"] = np.sqrt(a * (1.0 - a) / max(rays - 1, 1))
                else:
                    fields["absorptance_se"] = np.full_like(a, math.nan)
            sides.append(SideSpectrum(**fields))
        return cls(leaf, instrument, sides)

    @property
    def leaf(self) -> dict[str, Any]:
        """The leaf's parameters, with its ``model`` (a copy)."""
        return dict(self._leaf)

    @property
    def instrument(self) -> dict[str, Any]:
        """The instrument's settings: name, source, incidence_deg, rays, tolerance,
        seed, estimator (a copy)."""
        return dict(self._instrument)

    @property
    def rays(self) -> int:
        """Rays per side and wavelength."""
        return int(self._instrument["rays"])

    @property
    def sides(self) -> tuple[str, ...]:
        """The sides measured, in order."""
        return tuple(self._sides)

    def __getitem__(self, side: str) -> SideSpectrum:
        try:
            return self._sides[side]
        except KeyError:
            raise KeyError(
                f"no {side!r} side in this spectrum (measured: {', '.join(self._sides)})"
            ) from None

    def __contains__(self, side: object) -> bool:
        return side in self._sides

    def __iter__(self) -> Iterator[SideSpectrum]:
        return iter(self._sides.values())

    def __len__(self) -> int:
        return len(self._sides)

    def __repr__(self) -> str:
        inst = self._instrument
        sides = ", ".join(f"{s.side} ({len(s)} wavelengths)" for s in self)
        return (
            f"<Spectrum of {self._leaf.get('model', '?')} leaf: {sides}; "
            f"{inst.get('rays')} rays, {inst.get('source')} source at "
            f"{inst.get('incidence_deg')} deg>"
        )

    def to_json(self) -> dict[str, Any]:
        """The object ``phyllo spectrum --format json`` prints: ``{"leaf": {...},
        "instrument": {...}, "results": [{"side", "wavelength_nm", "reflectance",
        "reflectance_se", "transmittance", "transmittance_se", "absorptance"}, ...]}``
        with lists of floats (``json.dumps`` it to write it)."""
        return {
            "leaf": self.leaf,
            "instrument": self.instrument,
            "results": [
                {
                    "side": s.side,
                    **{c: getattr(s, c).tolist() for c in CSV_COLUMNS[1:]},
                    **({} if s.rays is None else {"rays": s.rays.tolist()}),
                }
                for s in self
            ],
        }

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """The CSV of ``phyllo spectrum`` (columns ``side, wavelength_nm,
        reflectance, reflectance_se, transmittance, transmittance_se, absorptance``,
        one row per side and wavelength, numbers as the CLI writes them).

        Returns the text; with ``path``, also writes it there atomically (a temporary
        file in the same directory, then a rename).
        """
        text = _phyllo.format_result("spectrum", self.to_json(), "csv")
        if path is not None:
            write_atomic(path, text.encode())
        return text

    def to_pandas(self) -> pandas.DataFrame:
        """A long-format DataFrame: one row per side and wavelength, with columns
        ``side, wavelength_nm, reflectance, reflectance_se, transmittance,
        transmittance_se, absorptance, absorptance_se``. Needs pandas."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(
                "Spectrum.to_pandas() needs pandas: pip install pandas "
                "(or pip install 'phyllo[pandas]')"
            ) from None
        columns: dict[str, Any] = {
            "side": np.concatenate(
                [np.full(len(s), s.side, dtype=object) for s in self]
            )
        }
        for name in _ARRAYS:
            columns[name] = np.concatenate([getattr(s, name) for s in self])
        return pd.DataFrame(columns)

    def plot(self, path: str | os.PathLike[str] | None = None, ax: Any = None) -> Any:
        """Draw the paper's Figure 5/6: reflectance and transmittance (two panels)
        against wavelength (nm), adaxial solid, abaxial dashed, with +-2 standard
        error bands. See :func:`phyllo.plot.plot_spectrum`; returns the Figure."""
        from phyllo.plot import plot_spectrum

        return plot_spectrum(self, path=path, ax=ax)


def _checked(value: Any, kind: type, what: str, allowed: str) -> Any:
    """``value`` if it is a ``kind``, else a ``ValueError`` (bad data, not a bad call)."""
    if not isinstance(value, kind):
        raise ValueError(f"invalid {what}: {type(value).__name__} (allowed: {allowed})")  # noqa: TRY004
    return value


def _key(obj: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in obj:
        raise ValueError(f"invalid {where}: missing key {key!r}")
    return obj[key]


def _numbers(values: Any, what: str) -> list[float]:
    """A JSON list of numbers; ``null`` is NaN (serde_json writes NaN as ``null``)."""
    values = _checked(values, list, what, "a list of numbers")
    try:
        return [math.nan if v is None else float(v) for v in values]
    except (TypeError, ValueError):
        raise ValueError(f"invalid {what}: not a list of numbers") from None


def _format_number(x: float) -> str:
    """A float as Rust's ``Display`` writes it (the CLI's CSV): the shortest text
    that reads back exactly, never in exponent form, no trailing ``.0``."""
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return np.format_float_positional(x, unique=True, trim="-")


def write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory and
    a rename, so that a failure never leaves a partial file. The file gets the usual
    permissions (0666 less the umask), as a plain ``open`` would give it."""
    path = os.fspath(path)
    directory, name = os.path.split(path)
    while True:
        tmp = os.path.join(directory, f".{name}.{secrets.token_hex(4)}.tmp")
        try:
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
            fd = os.open(tmp, flags, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def spectrum(
    leaf: Leaf,
    side: str = "adaxial",
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    incidence_deg: float = 8.0,
    source: str = "disk",
    rays: int | None = None,
    tolerance: float | None = None,
    seed: int = 0,
    threads: int | None = None,
    estimator: str | None = None,
    roulette: bool | None = None,
    grid: int | None = None,
) -> Spectrum:
    """Measure a leaf with the virtual spectrophotometer (spec 3.1).

    Parameters
    ----------
    leaf
        The :class:`~phyllo.Leaf`.
    side
        The side facing the light: ``"adaxial"`` (the face), ``"abaxial"`` (the back)
        or ``"both"`` (each measured separately).
    wavelengths_nm
        Wavelengths, nm: a number or a 1-D sequence; default the model's grid
        (``leaf.default_wavelengths_nm()``, 400-700 nm every 5 nm for ``abm97``).
    incidence_deg
        Nominal angle of incidence from the normal, degrees, in [0, 90).
    source
        ``"disk"`` (the paper's disk emitter and specimen, about +-15 degrees of
        spread) or ``"collimated"`` (every ray along the nominal direction).
    rays
        Exactly this many rays per side and wavelength; default: adaptive, from
        ``tolerance``.
    tolerance
        When ``rays`` is not given, adaptive precision: rays are shot in batches
        until 1.96 standard errors of every reflectance, transmittance and
        absorptance are below ``tolerance``, at most
        ``ceil(1.96**2 / (4 tolerance**2))`` per value (960,400 for the paper's
        0.001). ``SideSpectrum.rays`` says how many each value used.
    seed
        Seed of every random stream (an integer in [0, 2**64)); the same seed gives
        the same numbers whatever the thread count.
    threads
        Worker threads; default all cores.
    estimator
        ``"analog"`` (one walk per ray and wavelength, the paper's; the definition),
        ``"white"`` (spectral path reuse, spec 4.2: one walk per ray for every
        wavelength; only for models whose refractive indices do not vary with
        wavelength) or ``"exact"`` (no rays: the walk's expected values solved as a
        linear transport problem on a grid of direction cosines, milliseconds per
        spectrum; ``rays`` must be ``None`` and ``tolerance`` is ignored). Default:
        ``"white"`` where it applies (``abm97``), else ``"analog"``.
    roulette
        Russian roulette in the white estimator (unbiased; off, walks run until they
        leave the leaf).
    grid
        Cells of the exact solver's grid in ``mu = |cos theta|`` (a multiple of 4
        from 8 to 256; default 32 for ``abmb`` and ``abmu``, 24 for ``abm97`` and
        ``abm97-reduced``). Every value is solved on three nested grids of ``grid``,
        ``grid / 2`` and ``grid / 4`` cells and extrapolated; the ``*_se`` arrays
        then hold the discretisation error estimate (the larger change of R and T
        between ``grid`` and ``grid / 2``, conservative: typically fifty to a hundred
        times the actual error), and ``rays`` is 0. Only with ``estimator="exact"``.

    Returns
    -------
    Spectrum
        Reflectance, transmittance and absorptance with standard errors per side.

    Raises
    ------
    ValueError
        For any bad value, with one line naming the field, the value and what is
        allowed.
    KeyboardInterrupt
        On Ctrl-C (the run stops within one block of rays).
    """
    raw = _phyllo.measure_spectrum(
        leaf,
        side=side,
        wavelengths_nm=wavelengths_nm,
        incidence_deg=incidence_deg,
        source=source,
        rays=rays,
        tolerance=tolerance,
        seed=seed,
        threads=threads,
        estimator=estimator,
        roulette=roulette,
        grid=grid,
    )
    return _from_raw(raw)


def _from_raw(raw: Mapping[str, Any]) -> Spectrum:
    sides = [SideSpectrum(**r) for r in raw["results"]]
    return Spectrum(raw["leaf"], raw["instrument"], sides)


class PathSet:
    """A reusable set of walks (spec 4.2): made by :func:`walk`, evaluated by
    :meth:`spectrum` for any wavelengths and pigment contents without new walks.

    Memory is bounded whatever the rays: a histogram of path lengths through the
    absorbing mesophyll (63 KB per side), evaluated bin by bin to better than 2e-5 of
    each value for optical depths up to 10.
    """

    def __init__(self, raw: _phyllo.PathSet) -> None:
        self._raw = raw

    @property
    def leaf(self) -> Leaf:
        """The walked leaf."""
        return self._raw.leaf

    @property
    def rays(self) -> int:
        """Rays walked per side."""
        return self._raw.rays

    @property
    def sides(self) -> tuple[str, ...]:
        """The sides walked."""
        return tuple(self._raw.sides)

    def __repr__(self) -> str:
        return (
            f"<PathSet of {self.leaf.model} leaf: {', '.join(self.sides)}; "
            f"{self.rays} rays per side>"
        )

    def spectrum(
        self,
        wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
        leaf: Leaf | None = None,
        **changes: Any,
    ) -> Spectrum:
        """Reflectance and transmittance from the stored walks.

        ``changes`` are leaf parameters to change (``chlorophyll_ug_cm2=30``,
        ``carotenoids_ug_cm2=8``, ...), applied to ``leaf`` (default the walked one).
        Only changes of absorption are allowed; anything that changes the walk's
        geometry (an index, ``ob``, the thickness) raises ``ValueError``: walk again.
        """
        base = self.leaf if leaf is None else leaf
        if changes:
            base = base.replace(**changes)
        return _from_raw(self._raw.spectrum(base, wavelengths_nm))


def walk(
    leaf: Leaf,
    side: str = "adaxial",
    incidence_deg: float = 8.0,
    source: str = "disk",
    rays: int = 1_000_000,
    seed: int = 0,
    threads: int | None = None,
) -> PathSet:
    """Walk ``rays`` rays per side into ``leaf`` once, for :meth:`PathSet.spectrum`.

    The model's refractive indices must not vary with wavelength (``abm97``). The
    arguments are those of :func:`spectrum`.

    >>> import phyllo
    >>> paths = phyllo.walk(phyllo.Leaf.preset("soybean-1997"), rays=20_000)
    >>> paths.spectrum([550.0], chlorophyll_ug_cm2=30.0)["adaxial"].reflectance.shape
    (1,)
    """
    return PathSet(
        _phyllo.walk(
            leaf,
            side=side,
            incidence_deg=incidence_deg,
            source=source,
            rays=rays,
            seed=seed,
            threads=threads,
        )
    )
