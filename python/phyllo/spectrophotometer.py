"""The virtual spectrophotometer with an integrating sphere (spec 3.1, paper section 4).

:func:`spectrum` measures directional-hemispherical reflectance and transmittance of a
leaf with the analog estimator; the result is a :class:`Spectrum`, one
:class:`SideSpectrum` per side of the leaf facing the light. Its JSON and CSV forms
are those of ``phyllo spectrum --format json|csv``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._result import Result
from phyllo._utils import checked, frozen, key, numbers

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
    "absorptance_se",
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
            raise bad_input(
                f"invalid side: {self.side!r} (allowed: adaxial or abaxial)"
            )
        n = None
        for name in _ARRAYS:
            a = frozen(getattr(self, name), name=name, ndim=1)
            object.__setattr__(self, name, a)
            if n is None:
                n = len(a)
            elif len(a) != n:
                raise bad_input(
                    f"invalid {name}: {len(a)} values (allowed: {n}, one per wavelength)"
                )
        if self.rays is not None:
            r = frozen(self.rays, np.int64)
            if r.shape != (n,):
                raise bad_input(
                    f"invalid rays: shape {r.shape} (allowed: ({n},), one per wavelength)"
                )
            object.__setattr__(self, "rays", r)

    def __len__(self) -> int:
        return len(self.wavelength_nm)

    def __repr__(self) -> str:
        w = self.wavelength_nm
        span = f"{w[0]:g}-{w[-1]:g} nm" if len(w) else "no wavelengths"
        return f"<SideSpectrum {self.side}: {len(w)} wavelengths, {span}>"


class Spectrum(Result):
    """A spectrophotometer measurement: one :class:`SideSpectrum` per side.

    Index it by side (``spec["adaxial"]``), iterate over its sides, or export it:
    :meth:`to_json` (the CLI's JSON object), :meth:`to_text`, :meth:`to_csv`,
    :meth:`save` (the CLI's texts), :meth:`to_pandas`, :meth:`plot`. ``leaf`` and
    ``instrument`` are the dicts of the JSON form.
    """

    KIND = "spectrum"
    WHAT = "spectrum"

    def __init__(
        self,
        leaf: Mapping[str, Any],
        instrument: Mapping[str, Any],
        sides: Sequence[SideSpectrum],
    ) -> None:
        super().__init__(leaf, instrument)
        self._sides = {s.side: s for s in sides}
        if len(self._sides) != len(sides):
            raise bad_input(
                "invalid results: a side appears twice (allowed: each once)"
            )

    @classmethod
    def from_json(cls, obj: Mapping[str, Any] | str) -> Spectrum:
        """A spectrum from the JSON object (or its text) of ``phyllo spectrum --format
        json`` or :meth:`to_json`; ``ValueError`` if it is not one.

        That form has no absorptance standard error; it is rebuilt from the rays as
        ``sqrt(a (1 - a) / (rays - 1))`` (the analog estimator's), or NaN without them.
        """
        return super().from_json(obj)

    @classmethod
    def _from_object(cls, obj: Mapping[str, Any]) -> Spectrum:
        leaf, instrument, results = cls._parts(obj)
        sides = []
        for i, r in enumerate(results):
            where = f"results[{i}]"
            r = checked(r, Mapping, where, "an object")
            fields: dict[str, Any] = {"side": key(r, "side", where)}
            for name in _ARRAYS[:-1]:
                fields[name] = numbers(key(r, name, where), f"{where}.{name}")
            if "rays" in r:
                fields["rays"] = [int(x) for x in numbers(r["rays"], f"{where}.rays")]
            if "absorptance_se" in r:
                fields["absorptance_se"] = numbers(
                    r["absorptance_se"], f"{where}.absorptance_se"
                )
            else:
                # A file from before the field was written: its error is unknown
                # (no formula serves every estimator).
                a = np.asarray(fields["absorptance"], dtype=np.float64)
                fields["absorptance_se"] = np.full_like(a, math.nan)
            sides.append(SideSpectrum(**fields))
        return cls(leaf, instrument, sides)

    @property
    def instrument(self) -> dict[str, Any]:
        """The instrument's settings: name, source, incidence_deg, rays, tolerance,
        seed, estimator (a copy)."""
        return super().instrument

    @property
    def rays(self) -> int:
        """Rays per side and wavelength."""
        return int(self.instrument["rays"])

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
        inst = self.instrument
        sides = ", ".join(f"{s.side} ({len(s)} wavelengths)" for s in self)
        return (
            f"<Spectrum of {self._leaf.get('model', '?')} leaf: {sides}; "
            f"{inst.get('rays')} rays, {inst.get('source')} source at "
            f"{inst.get('incidence_deg')} deg>"
        )

    def to_json(self) -> dict[str, Any]:
        """The object ``phyllo spectrum --format json`` prints: ``{"leaf": {...},
        "instrument": {...}, "results": [{"side", "wavelength_nm", "reflectance",
        "reflectance_se", "transmittance", "transmittance_se", "absorptance",
        "absorptance_se", "rays"}, ...]}`` with lists of floats (``rays`` of ints, where known);
        :meth:`to_text` gives its text."""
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
        reflectance, reflectance_se, transmittance, transmittance_se, absorptance,
        absorptance_se``,
        one row per side and wavelength, numbers as the CLI writes them).

        Returns the text; with ``path``, also writes it there as the CLI writes its
        ``--out`` (:meth:`save`).
        """
        return super().to_csv(path)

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
        error bands; with ``path`` (a ``.png``), also save it. See
        :func:`phyllo.plot.plot_spectrum`; returns the Figure."""
        return super().plot(path, ax=ax)


def spectrum(
    leaf: Leaf,
    side: str | None = None,
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | str | None = None,
    incidence_deg: float | None = None,
    source: str | None = None,
    rays: int | None = None,
    tolerance: float | None = None,
    seed: int | None = None,
    threads: int | None = None,
    estimator: str | None = None,
    roulette: bool | None = None,
    grid: int | None = None,
) -> Spectrum:
    """Measure a leaf with the virtual spectrophotometer (spec 3.1).

    Every argument left ``None`` takes the core's default (the command line's), and
    the core refuses options that would do nothing: ``rays`` together with
    ``tolerance``, ``rays`` or ``tolerance`` with ``estimator="exact"``, ``grid``
    without it, ``roulette=False`` outside the white estimator.

    Parameters
    ----------
    leaf
        The :class:`~phyllo.Leaf`.
    side
        The side facing the light: ``"adaxial"`` (the face; default), ``"abaxial"``
        (the back) or ``"both"`` (each measured separately).
    wavelengths_nm
        Wavelengths, nm: a number, a 1-D sequence, or the command line's text
        (``"400:700:5"``, end included, or ``"450,550"``); default the model's grid
        (``leaf.default_wavelengths_nm()``, 400-700 nm every 5 nm for ``abm97``).
    incidence_deg
        Nominal angle of incidence from the normal, degrees, in [0, 90) (default 8,
        the paper's).
    source
        ``"disk"`` (default: the paper's disk emitter and specimen, about +-15
        degrees of spread) or ``"collimated"`` (every ray along the nominal
        direction).
    rays
        Exactly this many rays per side and wavelength (1 to 10**12); default:
        adaptive, from ``tolerance``.
    tolerance
        Adaptive precision (default 0.001, from 1e-6 to 0.5): rays are shot in
        batches until 1.96 standard errors of every reflectance, transmittance and
        absorptance are below ``tolerance``, at most
        ``ceil(1.96**2 / (4 tolerance**2))`` per value (960,400 for the paper's
        0.001). ``SideSpectrum.rays`` says how many each value used.
    seed
        Seed of every random stream (an integer in [0, 2**64), default 0); the same
        seed gives the same numbers whatever the thread count.
    threads
        Worker threads (1 to 1024); default all cores.
    estimator
        ``"analog"`` (one walk per ray and wavelength, the paper's; the definition),
        ``"white"`` (spectral path reuse, spec 4.2: one walk per ray for every
        wavelength; only for models whose refractive indices do not vary with
        wavelength) or ``"exact"`` (no rays: the walk's expected values solved as a
        linear transport problem on a grid of direction cosines, milliseconds per
        spectrum; ``rays`` and ``tolerance`` must be ``None``). Default:
        ``"white"`` where it applies (``abm97``), else ``"analog"``.
    roulette
        Russian roulette in the white estimator (default on; unbiased; off, walks
        run until they leave the leaf). ``True``/``False`` or numpy booleans.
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
    RuntimeError
        For a result that is not finite (an internal error; please report it).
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
    side: str | None = None,
    incidence_deg: float = 8.0,
    source: str | None = None,
    rays: int | None = None,
    seed: int | None = None,
    threads: int | None = None,
) -> PathSet:
    """Walk ``rays`` rays per side (default 1,000,000) into ``leaf`` once, for
    :meth:`PathSet.spectrum`.

    Path sets need a model whose refractive indices do not vary with wavelength
    (``abm97``, ``abm97-reduced``). The other arguments are those of
    :func:`spectrum`, ``None`` taking the same defaults.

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


class Prepared:
    """A leaf's exact-solver geometry, prepared once by :func:`prepare`: the
    operators of every interface, the lobe kernels and the clear layers eliminated,
    per wavelength. :meth:`spectrum` and :meth:`spectra` then solve any leaf with the
    same model, refractive indices and lobes (pigments, water, dry matter and
    thicknesses free) for the price of its absorbing core alone, with exactly the
    values of ``spectrum(leaf, estimator="exact")``. Inversions and look-up tables
    call it many times.
    """

    def __init__(self, raw: _phyllo.Prepared) -> None:
        self._raw = raw

    @property
    def leaf(self) -> Leaf:
        """The leaf the geometry was prepared from."""
        return self._raw.leaf

    @property
    def sides(self) -> tuple[str, ...]:
        """The sides solved, in order."""
        return tuple(self._raw.sides)

    @property
    def wavelengths_nm(self) -> npt.NDArray[np.float64]:
        """The wavelengths, nm."""
        return self._raw.wavelengths_nm

    @property
    def grid(self) -> int:
        """The finest grid's cell count."""
        return self._raw.grid

    @property
    def tabulated(self) -> bool:
        """Whether spectra come from the optical-depth table (``table=True``)."""
        return self._raw.tabulated

    def __repr__(self) -> str:
        return (
            f"<Prepared {self.leaf.model} geometry: {', '.join(self.sides)}; "
            f"{len(self.wavelengths_nm)} wavelengths, grid {self.grid}>"
        )

    def spectrum(self, leaf: Leaf | None = None, **changes: Any) -> Spectrum:
        """The exact spectrum of ``leaf`` (default the prepared one) with ``changes``
        (leaf parameters: ``chlorophyll_a_g_cm3=0.004``, ``thickness_m=2e-4``, ...).
        A change of geometry (an index, a lobe) raises ``ValueError``: prepare
        again."""
        base = self.leaf if leaf is None else leaf
        if changes:
            base = base.replace(**changes)
        return _from_raw(self._raw.spectrum(base))

    def spectra(self, leaves: Sequence[Leaf]) -> dict[str, Any]:
        """The exact spectra of many leaves in parallel: arrays ``reflectance``,
        ``transmittance``, ``reflectance_se`` and ``transmittance_se`` of shape
        ``(len(leaves), len(sides), len(wavelengths_nm))``, with ``side`` and
        ``wavelength_nm``."""
        return dict(self._raw.spectra(list(leaves)))


def prepare(
    leaf: Leaf,
    side: str | None = None,
    incidence_deg: float = 8.0,
    source: str | None = None,
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    grid: int | None = None,
    threads: int | None = None,
    table: bool = False,
) -> Prepared:
    """Prepare ``leaf``'s exact-solver geometry once, for :meth:`Prepared.spectrum`.

    The arguments are those of :func:`spectrum` with ``estimator="exact"``
    (``wavelengths_nm`` default the model's grid, ``grid`` the model's). With
    ``table``, a geometry with one absorbing layer (``abm97``, ``abmb``) is solved at
    fixed optical depths of that layer (each the first time a leaf needs it) and
    spectra are interpolated from them (``Prepared.tabulated``): within 3e-8 and a
    tenth of the solver's reported error of the exact values, about 25 times faster
    a leaf.

    >>> import phyllo
    >>> p = phyllo.prepare(phyllo.Leaf.preset("soybean-0219"), wavelengths_nm=[550.0])
    >>> p.spectrum(chlorophyll_a_g_cm3=0.004)["adaxial"].reflectance.shape
    (1,)
    """
    return Prepared(
        _phyllo.prepare(
            leaf,
            side=side,
            incidence_deg=incidence_deg,
            source=source,
            wavelengths_nm=wavelengths_nm,
            grid=grid,
            threads=threads,
            table=table,
        )
    )
