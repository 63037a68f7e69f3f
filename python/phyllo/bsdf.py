"""The leaf as a BSDF for renderers: sampling by the model's walk, a tabulated BSDF.

Conventions (the same as pbrt's and Mitsuba's local shading frame):

- ``+z`` is the adaxial normal (the leaf's face; the shading normal in a renderer);
- directions are unit vectors pointing *away* from the surface: ``wi`` toward where
  the light comes from, ``wo`` toward where it leaves; ``wi[2] > 0`` lights the
  adaxial side, ``wi[2] < 0`` the abaxial side;
- ``wi[2] * wo[2] > 0`` is reflection, ``< 0`` transmission;
- ``f(wi, wo)`` (1/sr) is the BRDF/BTDF of the goniophotometer (spec 3.2): light of
  flux ``Phi`` from ``wi`` leaves into ``d omega`` with flux
  ``Phi f |cos theta_o| d omega``. :meth:`Bsdf.eval` returns ``f`` *without* the
  cosine; the weight of :meth:`Bsdf.sample` is ``f |cos theta_o| / pdf``.

:meth:`Bsdf.sample` walks the model's own random walk (spec 1.1), an exact importance
sampler of ``f |cos theta_o|``: for ``abm97`` one walk without absorption serves
every wavelength of the sample, weighted by ``exp(-a(lambda) L)`` (spec 4.2, with
Russian roulette); for ``abmb``/``abmu``, whose refractive indices vary with
wavelength, one wavelength of the sample (drawn uniformly) is walked with the analog
estimator and weighted ``k`` (the number of wavelengths), the others 0: unbiased for
every wavelength (pbrt-v4's termination of secondary wavelengths).

:meth:`Bsdf.eval` and :meth:`Bsdf.pdf` read a :class:`BsdfTable`: goniophotometer
data from a collimated beam at a grid of incidence angles, symmetrised about the plane
of incidence and normalised so that each tabulated BRDF/BTDF integrates to the exact
solver's reflectance/transmittance. ``eval`` is bilinear in the exit direction
between patch centres (where the values sit), the normalisation being of that
interpolant (:meth:`BsdfTable.integration_weights_sr`), so no patch edges show in a
render; ``pdf`` is constant within a patch. Both are linear between incidences and
wavelengths (the table's end values beyond its wavelength grid).

>>> import numpy as np, phyllo
>>> bsdf = phyllo.Bsdf(phyllo.Leaf.preset("soybean-1997"))
>>> s = bsdf.sample(np.array([[0.0, 0.0, 1.0]] * 4), [450.0, 550.0, 650.0, 750.0])
>>> s.weight.shape
(4, 4)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._phyllo import Leaf

__all__ = ["Bsdf", "BsdfSample", "BsdfTable"]

#: Side index of the table's first axis.
SIDES = ("adaxial", "abaxial")


def _vectors(values: npt.ArrayLike, name: str) -> np.ndarray:
    """Directions, shape ``(n, 3)``: finite and not of length 0 (they need not be
    unit vectors); one-line ``ValueError`` naming ``name`` and the first bad row."""
    a = np.ascontiguousarray(values, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,):
        a = a.reshape(1, 3)
    if a.ndim != 2 or a.shape[1] != 3:
        raise bad_input(
            f"invalid {name}: shape {a.shape} (allowed: unit vectors, shape (n, 3))"
        )
    # One pass for the usual batch: every squared length finite and positive (a
    # length that overflows or underflows is left to the core's own check).
    l2 = np.einsum("ij,ij->i", a, a)
    if np.isfinite(l2).all() and (l2 > 0.0).all():
        return a
    bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1) | ~np.any(a != 0.0, axis=1))
    if len(bad):
        i = int(bad[0])
        row = ", ".join(f"{x:g}" for x in a[i])
        raise bad_input(
            f"invalid {name}: row {i} is ({row}) (allowed: finite directions of "
            "nonzero length)"
        )
    return a


def _exits(wo: npt.ArrayLike, wi: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """:meth:`Bsdf.eval`'s and :meth:`Bsdf.pdf`'s exit directions checked as
    :func:`_vectors` checks them, except that a row of zeros (an absorbed sample's
    ``wo``, as :meth:`Bsdf.sample` gives it) is taken, with value 0: returns the
    directions with those rows replaced by ``wi``'s (so that the core solves a valid
    query) and the mask of those rows (``None`` where there are none)."""
    a = np.ascontiguousarray(wo, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,):
        a = a.reshape(1, 3)
    if a.shape != wi.shape:
        raise bad_input(
            f"invalid wo: shape {a.shape} (allowed: the shape of wi, {wi.shape})"
        )
    dead = ~np.any(a != 0.0, axis=1)
    if not dead.any():
        return _vectors(a, "wo"), None
    a = a.copy()
    a[dead] = wi[dead]
    return _vectors(a, "wo"), dead


def _keys(values: npt.ArrayLike) -> np.ndarray:
    """Walk keys, integers from 0 to 2^64 - 1; one-line ``ValueError`` otherwise."""
    a = np.asarray(values)
    if a.dtype.kind == "O":
        items = a.ravel().tolist()
        if all(isinstance(x, int) and not isinstance(x, bool) for x in items) and all(
            0 <= x < 2**64 for x in items
        ):
            a = np.array(items, dtype=np.uint64)
    ok = a.dtype.kind == "u" or (a.dtype.kind == "i" and not np.any(a < 0))
    if not ok:
        shown = repr(values)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise bad_input(
            f"invalid keys: {shown} (allowed: integers from 0 to 2^64 - 1, one per "
            "query)"
        )
    return np.ascontiguousarray(a, dtype=np.uint64).reshape(-1)


def _wavelengths(values: npt.ArrayLike, n: int) -> tuple[np.ndarray, int]:
    a = np.ascontiguousarray(values, dtype=np.float64)
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim == 1:
        if a.size == 0:
            raise bad_input(
                "invalid wavelengths_nm: (none) (allowed: at least one wavelength, nm)"
            )
        return a, a.size
    if a.ndim == 2 and a.shape[0] == n and a.shape[1] > 0:
        return a.reshape(-1), a.shape[1]
    raise bad_input(
        f"invalid wavelengths_nm: shape {a.shape} (allowed: (k,) shared by every query "
        f"or ({n}, k), nm)"
    )


@dataclasses.dataclass(frozen=True)
class BsdfSample:
    """Samples of :meth:`Bsdf.sample` (numpy arrays, row ``i`` for query ``i``)."""

    #: Exit directions, ``(n, 3)``, unit, pointing away from the leaf (meaningless
    #: where ``absorbed``).
    wo: np.ndarray
    #: ``f |cos theta_o| / pdf`` per wavelength, ``(n, k)``; 0 where absorbed.
    weight: np.ndarray
    #: True where the sample left through the other side of the leaf, ``(n,)``.
    is_transmission: np.ndarray
    #: True where the walk ended inside the leaf (all weights 0), ``(n,)``.
    absorbed: np.ndarray

    def __len__(self) -> int:
        return int(self.wo.shape[0])


@dataclasses.dataclass(frozen=True, eq=False)
class BsdfTable:
    """The tabulated BSDF of a leaf (see the module documentation).

    Axis 0 of every array is the side of the light: 0 adaxial, 1 abaxial. Patches:
    polar bands of the exit hemisphere (``theta_edges_deg``, 0 = along its normal) by
    azimuth bins (``phi_edges_deg``, relative to the forward direction, the azimuth of
    ``-wi``: the specular direction for reflection, straight through for
    transmission; bins centred on multiples of the bin width).
    """

    #: Wavelengths, nm, ``(W,)``.
    wavelengths_nm: np.ndarray
    #: Incidence angles (polar angle of ``wi`` from its side's normal), degrees, ``(I,)``.
    incidence_deg: np.ndarray
    #: Polar band edges of an exit hemisphere, degrees, ``(B + 1,)``.
    theta_edges_deg: np.ndarray
    #: Azimuth bin edges, degrees, ``(P + 1,)``.
    phi_edges_deg: np.ndarray
    #: BRDF, 1/sr, ``(2, I, B, P, W)``, at the patch centres.
    brdf: np.ndarray
    #: BTDF, 1/sr, ``(2, I, B, P, W)``.
    btdf: np.ndarray
    #: Density of sampled exits into the reflection hemisphere, 1/sr, ``(2, I, B, P)``.
    pdf_reflect: np.ndarray
    #: The same into the transmission hemisphere, 1/sr, ``(2, I, B, P)``.
    pdf_transmit: np.ndarray
    #: Reflectance the BRDF integrates to (exact solver, collimated), ``(2, I, W)``.
    reflectance: np.ndarray
    #: Transmittance the BTDF integrates to, ``(2, I, W)``.
    transmittance: np.ndarray
    #: The leaf's parameters (with its ``model`` key).
    leaf: dict[str, Any]
    #: Walks per (side, incidence) (``abm97``) or per (side, incidence, wavelength).
    rays: int
    #: Seed of the table's walks.
    seed: int

    #: The array fields, in order.
    ARRAYS = (
        "wavelengths_nm",
        "incidence_deg",
        "theta_edges_deg",
        "phi_edges_deg",
        "brdf",
        "btdf",
        "pdf_reflect",
        "pdf_transmit",
        "reflectance",
        "transmittance",
    )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BsdfTable):
            return NotImplemented
        return (
            all(
                np.array_equal(getattr(self, a), getattr(other, a)) for a in self.ARRAYS
            )
            and self.leaf == other.leaf
            and self.rays == other.rays
            and self.seed == other.seed
        )

    @property
    def shape(self) -> tuple[int, int, int, int, int]:
        """``(2, I, B, P, W)``."""
        return tuple(self.brdf.shape)  # type: ignore[return-value]

    def projected_solid_angle_sr(self) -> np.ndarray:
        """Projected solid angle of each patch, sr, ``(B, P)`` (sums to pi)."""
        t = np.radians(self.theta_edges_deg)
        dphi = np.radians(np.diff(self.phi_edges_deg))
        band = 0.5 * (np.sin(t[1:]) ** 2 - np.sin(t[:-1]) ** 2)
        return band[:, None] * dphi[None, :]

    def integration_weights_sr(self) -> np.ndarray:
        """Weights ``W``, sr, ``(B, P)``, such that ``(brdf * W).sum()`` over a
        hemisphere's patches is the exact integral of the bilinearly interpolated
        ``f |cos theta|`` that :meth:`Bsdf.eval` returns (sums to pi)."""
        b, p = self.theta_edges_deg.size - 1, self.phi_edges_deg.size - 1
        w = np.asarray(_phyllo.BsdfTableData.integration_weights_sr(b, p))
        return np.repeat(w[:, None], p, axis=1)

    def solid_angle_sr(self) -> np.ndarray:
        """Solid angle of each patch, sr, ``(B, P)`` (sums to 2 pi)."""
        t = np.radians(self.theta_edges_deg)
        dphi = np.radians(np.diff(self.phi_edges_deg))
        band = np.cos(t[:-1]) - np.cos(t[1:])
        return band[:, None] * dphi[None, :]

    @classmethod
    def _from_raw(cls, raw: Any, leaf: Leaf) -> BsdfTable:
        d = raw.arrays()
        w, i = d["wavelengths_nm"].size, d["incidence_deg"].size
        b, p = d["theta_edges_deg"].size - 1, d["phi_edges_deg"].size - 1
        arrays = {
            "brdf": (2, i, b, p, w),
            "btdf": (2, i, b, p, w),
            "pdf_reflect": (2, i, b, p),
            "pdf_transmit": (2, i, b, p),
            "reflectance": (2, i, w),
            "transmittance": (2, i, w),
        }
        fields = {k: d[k] for k in cls.ARRAYS[:4]}
        for k, shape in arrays.items():
            fields[k] = d[k].reshape(shape)
        for v in fields.values():
            v.setflags(write=False)
        return cls(
            leaf=leaf.to_dict(), rays=int(d["rays"]), seed=int(d["seed"]), **fields
        )

    def _to_raw(self) -> Any:
        b, p = self.theta_edges_deg.size - 1, self.phi_edges_deg.size - 1
        want_t = np.linspace(0.0, 90.0, b + 1)
        dphi = 360.0 / p
        want_p = (np.arange(p + 1) - 0.5) * dphi
        if b < 1 or not np.allclose(self.theta_edges_deg, want_t, rtol=0, atol=1e-9):
            raise bad_input(
                f"invalid theta_edges_deg: {self.theta_edges_deg.tolist()} (allowed: "
                "equal bands from 0 to 90 degrees)"
            )
        if p < 1 or not np.allclose(self.phi_edges_deg, want_p, rtol=0, atol=1e-9):
            raise bad_input(
                f"invalid phi_edges_deg: {self.phi_edges_deg.tolist()} (allowed: equal "
                "bins centred on multiples of 360/P degrees, from -180/P)"
            )

        def flat(name: str) -> list[float]:
            return (
                np.ascontiguousarray(getattr(self, name), dtype=np.float64)
                .ravel()
                .tolist()
            )

        return _phyllo.BsdfTableData.from_arrays(
            flat("wavelengths_nm"),
            flat("incidence_deg"),
            b,
            p,
            flat("brdf"),
            flat("btdf"),
            flat("pdf_reflect"),
            flat("pdf_transmit"),
            flat("reflectance"),
            flat("transmittance"),
            int(self.rays),
            int(self.seed),
        )


class Bsdf:
    """The leaf as a BSDF (see the module documentation for the conventions).

    Parameters
    ----------
    leaf
        The :class:`~phyllo.Leaf`.
    wavelengths_nm
        The table's wavelengths, nm (increasing); default 400-800 nm every 10 nm for
        ``abm97``, the data's range every 50 nm for ``abmb``/``abmu``.
    incidence_deg
        The table's incidence angles, degrees (increasing, in [0, 90)); default
        0, 10, ..., 80, 85, 89.
    patches
        The table's exit patches ``"THETAxPHI"``: THETA polar bands over the sphere
        (half per hemisphere), PHI azimuth bins (even); default ``"18x36"`` (10 degrees).
    rays
        The table's walks per side and incidence (``abm97``, default 200,000: one set
        of walks serves every wavelength) or per side, incidence and wavelength
        (``abmb``/``abmu``, default 20,000, analog).
    seed
        Seed of the table's walks.
    threads
        Worker threads for building the table; default all cores.

    The sampler is ready at once; the table is built on the first use of
    :meth:`eval`, :meth:`pdf` or :attr:`table` (about 3 s for ``abm97`` on 2 cores).
    """

    def __init__(
        self,
        leaf: Leaf,
        *,
        wavelengths_nm: Sequence[float] | npt.ArrayLike | None = None,
        incidence_deg: Sequence[float] | npt.ArrayLike | None = None,
        patches: str = "18x36",
        rays: int | None = None,
        seed: int = 0,
        threads: int | None = None,
    ) -> None:
        if not isinstance(leaf, Leaf):
            raise TypeError(f"invalid leaf: {leaf!r} (allowed: a phyllo.Leaf)")
        self._leaf = leaf
        self._sampler = _phyllo.BsdfSampler(leaf)

        def floats(v: Any) -> list[float] | None:
            return None if v is None else np.atleast_1d(np.asarray(v, float)).tolist()

        self._build_args = {
            "wavelengths_nm": floats(wavelengths_nm),
            "incidence_deg": floats(incidence_deg),
            "patches": patches,
            "rays": rays,
            "seed": seed,
            "threads": threads,
        }
        self._raw_table: Any = None
        self._table: BsdfTable | None = None

    @classmethod
    def from_table(cls, leaf: Leaf, table: BsdfTable) -> Bsdf:
        """A BSDF whose :meth:`eval` and :meth:`pdf` read ``table`` (no rebuild).

        The table must have been built for ``leaf`` (its ``leaf`` field, which
        :func:`phyllo.export.write_bdf_npz` keeps, equals ``leaf.to_dict()``);
        ``ValueError`` in one line otherwise."""
        if not isinstance(table, BsdfTable):
            raise TypeError(f"invalid table: {table!r} (allowed: a phyllo.BsdfTable)")
        b = cls(leaf)
        mine = leaf.to_dict()
        if dict(table.leaf) != mine:
            names = [
                k for k in {**mine, **table.leaf} if table.leaf.get(k) != mine.get(k)
            ]
            k = names[0]
            raise bad_input(
                f"invalid table: built for another leaf ({k} {table.leaf.get(k)!r}, "
                f"not {mine.get(k)!r}; allowed: a table of this leaf)"
            )
        b._raw_table = table._to_raw()
        b._table = table
        return b

    @property
    def leaf(self) -> Leaf:
        """The leaf."""
        return self._leaf

    @property
    def wavelength_range_nm(self) -> tuple[float, float]:
        """The wavelengths :meth:`sample` accepts, nm (the model's data range)."""
        return tuple(self._sampler.wavelength_range_nm)  # type: ignore[return-value]

    @property
    def reuses_paths(self) -> bool:
        """True when one walk serves every wavelength (``abm97``); False when each
        sample walks one hero wavelength (``abmb``, ``abmu``)."""
        return bool(self._sampler.reuses_paths)

    def _raw(self) -> Any:
        if self._raw_table is None:
            self._raw_table = _phyllo.BsdfTableData.build(
                self._leaf, **self._build_args
            )
        return self._raw_table

    @property
    def table(self) -> BsdfTable:
        """The tabulated BSDF (built on first use)."""
        if self._table is None:
            self._table = BsdfTable._from_raw(self._raw(), self._leaf)
        return self._table

    def sample(
        self,
        wi: npt.ArrayLike,
        wavelengths_nm: npt.ArrayLike,
        *,
        seed: int | None = None,
        keys: npt.ArrayLike | None = None,
        roulette: bool | np.bool_ | None = None,
        threads: int | None = None,
    ) -> BsdfSample:
        """Sample exits for light from ``wi`` (``(n, 3)``) at ``wavelengths_nm``
        (``(k,)`` shared, or ``(n, k)``, nm, within :attr:`wavelength_range_nm`).

        Query ``i`` walks on the random stream keyed by ``(seed, keys[i])`` (``i``
        without ``keys``): reproducible whatever the thread count. ``roulette``
        (``True`` or ``False``, numpy booleans too): Russian roulette on the largest
        weight (``abm97``; unbiased). ``wi`` must be finite and of nonzero length; a
        grazing ``wi`` (``wi[2] == 0``) gives an absorbed sample. The interpreter is
        released.
        """
        w = _vectors(wi, "wi")
        lam, k = _wavelengths(wavelengths_nm, w.shape[0])
        key_arr = None if keys is None else _keys(keys)
        wo, weight, tr, ab = self._sampler.sample(
            w.reshape(-1), lam, k, seed, key_arr, roulette, threads
        )
        return BsdfSample(
            wo=wo.reshape(-1, 3),
            weight=weight.reshape(-1, k),
            is_transmission=tr,
            absorbed=ab,
        )

    def eval(
        self, wi: npt.ArrayLike, wo: npt.ArrayLike, wavelengths_nm: npt.ArrayLike
    ) -> np.ndarray:
        """The BSDF ``f(wi, wo)``, 1/sr, without the cosine factor, ``(n, k)``
        (from the table; 0 for grazing directions, and for a ``wo`` of zeros, an
        absorbed sample's). The wavelengths must lie in :attr:`wavelength_range_nm`,
        as for :meth:`sample`."""
        a = _vectors(wi, "wi")
        b, dead = _exits(wo, a)
        lam, k = _wavelengths(wavelengths_nm, a.shape[0])
        # The sampler's own check of the wavelengths, on an empty batch.
        distinct = np.unique(lam)
        self._sampler.sample(np.zeros(0), distinct, distinct.size)
        f = self._raw().eval(a.reshape(-1), b.reshape(-1), lam, k).reshape(-1, k)
        if dead is not None:
            f[dead] = 0.0
        return f

    def pdf(self, wi: npt.ArrayLike, wo: npt.ArrayLike) -> np.ndarray:
        """The density of :meth:`sample`'s ``wo``, 1/sr, ``(n,)`` (from the table;
        0 for a ``wo`` of zeros, an absorbed sample's)."""
        a = _vectors(wi, "wi")
        b, dead = _exits(wo, a)
        p = self._raw().pdf(a.reshape(-1), b.reshape(-1))
        if dead is not None:
            p[dead] = 0.0
        return p

    def __repr__(self) -> str:
        built = "built" if self._raw_table is not None else "not built"
        return f"Bsdf({self._leaf.model}, table {built})"
