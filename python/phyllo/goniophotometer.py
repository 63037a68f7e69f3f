"""The virtual goniophotometer (spec 3.2, paper section 4.1, eqs. 12-13).

:func:`goniophotometer` measures the BRDF and BTDF of a leaf on a collector sphere
divided into ``theta x phi`` patches (default the paper's 20 x 40: nine-degree polar
bands, ten per hemisphere, and nine-degree azimuth bins). A patch's value is
``f = m / (N * Omega_p)`` (1/sr) with ``m`` its rays, ``N`` the rays shot and
``Omega_p = (sin^2 theta_2 - sin^2 theta_1) / 2 * delta_phi`` its projected solid
angle, so ``sum(f * Omega_p)`` over a hemisphere is the reflectance (transmittance).

Collector frame: the illuminated side is up. The BRDF's polar angle is measured from
the normal on the illuminated side, the BTDF's from the normal on the other side; the
azimuth increases counter-clockwise seen from above the illuminated side, and the
source sits at azimuth ``azimuth_deg`` (default 0), so by default the patches at
azimuth 0 look back at the source and those at 180 degrees hold the mirror (and the
straight-through) direction. Azimuth bins are centred on multiples of their width.

The result is a :class:`BDF`; its JSON and CSV forms are those of ``phyllo gonio
--format json|csv``.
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
from phyllo._utils import checked, frozen, key, numbers

if TYPE_CHECKING:
    import numpy.typing as npt

    from phyllo._phyllo import Leaf

#: The columns of :meth:`BDF.to_csv` (and of ``phyllo gonio``'s CSV).
CSV_COLUMNS = (
    "incidence_deg",
    "side",
    "wavelength_nm",
    "hemisphere",
    "theta_lo_deg",
    "theta_hi_deg",
    "phi_lo_deg",
    "phi_hi_deg",
    "bdf",
    "bdf_se",
)

_PATCH_ARRAYS = ("brdf", "brdf_se", "btdf", "btdf_se")
_ROW_FLOATS = (
    "wavelength_nm",
    "incidence_deg",
    "reflectance",
    "reflectance_se",
    "transmittance",
    "transmittance_se",
    "absorptance",
)
_ROW_INTS = ("rays", "events")


class BDF(Result):
    """A goniophotometer measurement: BRDF and BTDF per patch.

    One *row* per (side, wavelength, incidence), in that order; with one side and
    one wavelength the rows are the incidence angles. Arrays (read-only):

    - ``brdf``, ``brdf_se``, ``btdf``, ``btdf_se``: shape ``(rows, n_theta, n_phi)``,
      1/sr; ``brdf[r, i, j]`` is the patch between polar edges ``i, i+1`` of the
      reflection hemisphere and azimuth edges ``j, j+1``, ``btdf`` likewise for the
      transmission hemisphere; ``*_se`` their standard errors.
    - ``theta_edges_deg`` (``n_theta + 1``, 0-90 degrees from the hemisphere's
      normal), ``phi_edges_deg`` (``n_phi + 1``), ``projected_solid_angle_sr``
      (``n_theta``, the same for every azimuth bin).
    - per row: ``side`` (a tuple of ``"adaxial"``/``"abaxial"``), ``wavelength_nm``,
      ``incidence_deg``, ``reflectance``, ``transmittance`` (directional-hemispherical,
      the patches' totals), their ``*_se``, ``absorptance``, ``rays``, ``events``
      (interface visits).

    ``leaf`` and ``instrument`` are the dicts of the JSON form; :meth:`to_json`,
    :meth:`to_text`, :meth:`to_csv` and :meth:`save` give ``phyllo gonio``'s JSON
    and CSV.
    """

    KIND = "bdf"
    WHAT = "gonio result"

    def __init__(
        self, leaf: Mapping[str, Any], instrument: Mapping[str, Any], **arrays: Any
    ):
        super().__init__(leaf, instrument)
        self.side: tuple[str, ...] = tuple(str(s) for s in arrays["side"])
        rows = len(self.side)
        self.theta_edges_deg = frozen(arrays["theta_edges_deg"])
        self.phi_edges_deg = frozen(arrays["phi_edges_deg"])
        self.projected_solid_angle_sr = frozen(arrays["projected_solid_angle_sr"])
        shape = (rows, len(self.theta_edges_deg) - 1, len(self.phi_edges_deg) - 1)
        for name in _PATCH_ARRAYS:
            a = frozen(arrays[name])
            if a.shape != shape:
                raise bad_input(f"invalid {name}: shape {a.shape} (allowed: {shape})")
            setattr(self, name, a)
        for name in _ROW_FLOATS:
            a = frozen(arrays[name])
            if a.shape != (rows,):
                raise bad_input(f"invalid {name}: shape {a.shape} (allowed: ({rows},))")
            setattr(self, name, a)
        for name in _ROW_INTS:
            setattr(self, name, frozen(arrays[name], np.int64))

    # Declared for type checkers; set in __init__.
    brdf: npt.NDArray[np.float64]
    brdf_se: npt.NDArray[np.float64]
    btdf: npt.NDArray[np.float64]
    btdf_se: npt.NDArray[np.float64]
    wavelength_nm: npt.NDArray[np.float64]
    incidence_deg: npt.NDArray[np.float64]
    reflectance: npt.NDArray[np.float64]
    reflectance_se: npt.NDArray[np.float64]
    transmittance: npt.NDArray[np.float64]
    transmittance_se: npt.NDArray[np.float64]
    absorptance: npt.NDArray[np.float64]
    rays: npt.NDArray[np.int64]
    events: npt.NDArray[np.int64]

    @property
    def instrument(self) -> dict[str, Any]:
        """The instrument's settings: name, source, incidence_deg, azimuth_deg,
        patches, rays, seed, estimator (a copy)."""
        return super().instrument

    @property
    def azimuth_deg(self) -> float:
        """Azimuth of the source, degrees (0 unless set)."""
        return float(self.instrument.get("azimuth_deg", 0.0))

    def __len__(self) -> int:
        return len(self.side)

    def __repr__(self) -> str:
        _, nt, nphi = self.brdf.shape
        angles = ", ".join(f"{a:g}" for a in self.incidence_deg)
        return (
            f"<BDF of {self._leaf.get('model', '?')} leaf: {len(self)} rows "
            f"(incidence {angles} deg), {nt} x {nphi} patches per hemisphere>"
        )

    def phi_bin(self, phi_deg: float) -> int:
        """The azimuth bin that contains ``phi_deg`` (degrees, any real)."""
        e = self.phi_edges_deg
        width = e[1] - e[0]
        return math.floor((phi_deg - e[0]) / width) % (len(e) - 1)

    def plane_of_incidence(
        self, which: str = "brdf"
    ) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]
    ]:
        """The BDF in the plane of incidence (the paper's Figure 7).

        Returns ``(angle_deg, value, se)``: ``angle_deg`` (``2 n_theta``) are the
        polar band centres, negative toward the source (azimuth ``azimuth_deg``) and
        positive away from it (azimuth ``azimuth_deg + 180``, the mirror and
        straight-through side); ``value`` and ``se`` have shape ``(rows, 2 n_theta)``.
        ``which`` is ``"brdf"`` or ``"btdf"``.
        """
        if which not in ("brdf", "btdf"):
            raise bad_input(f"invalid which: {which!r} (allowed: 'brdf' or 'btdf')")
        f = getattr(self, which)
        se = getattr(self, f"{which}_se")
        centres = 0.5 * (self.theta_edges_deg[:-1] + self.theta_edges_deg[1:])
        jb = self.phi_bin(self.azimuth_deg)
        jf = self.phi_bin(self.azimuth_deg + 180.0)
        angle = np.concatenate([-centres[::-1], centres])
        value = np.concatenate([f[:, ::-1, jb], f[:, :, jf]], axis=1)
        err = np.concatenate([se[:, ::-1, jb], se[:, :, jf]], axis=1)
        return angle, value, err

    def to_json(self) -> dict[str, Any]:
        """The object ``phyllo gonio --format json`` prints: ``{"leaf", "instrument",
        "results": [{"incidence_deg", "side", "wavelength_nm", "theta_edges_deg",
        "phi_edges_deg", "projected_solid_angle_sr", "brdf", "brdf_se", "btdf",
        "btdf_se", "reflectance", "reflectance_se", "transmittance",
        "transmittance_se", "absorptance", "rays", "events"}]}`` with nested lists
        (``brdf[i][j]`` as in the arrays)."""
        results = []
        for r in range(len(self)):
            results.append(
                {
                    "incidence_deg": float(self.incidence_deg[r]),
                    "side": self.side[r],
                    "wavelength_nm": float(self.wavelength_nm[r]),
                    "theta_edges_deg": self.theta_edges_deg.tolist(),
                    "phi_edges_deg": self.phi_edges_deg.tolist(),
                    "projected_solid_angle_sr": self.projected_solid_angle_sr.tolist(),
                    **{n: getattr(self, n)[r].tolist() for n in _PATCH_ARRAYS},
                    **{n: float(getattr(self, n)[r]) for n in _ROW_FLOATS[2:]},
                    **{n: int(getattr(self, n)[r]) for n in _ROW_INTS},
                }
            )
        return {"leaf": self.leaf, "instrument": self.instrument, "results": results}

    @classmethod
    def from_json(cls, obj: Mapping[str, Any] | str) -> BDF:
        """A BDF from the JSON object (or its text) of ``phyllo gonio --format json``
        or :meth:`to_json`; ``ValueError`` if it is not one."""
        return super().from_json(obj)

    @classmethod
    def _from_object(cls, obj: Mapping[str, Any]) -> BDF:
        leaf, instrument, results = cls._parts(obj, nonempty=True)
        arrays: dict[str, Any] = {"side": []}
        for name in (*_PATCH_ARRAYS, *_ROW_FLOATS, *_ROW_INTS):
            arrays[name] = []
        for k, r in enumerate(results):
            where = f"results[{k}]"
            r = checked(r, Mapping, where, "an object")
            if k == 0:
                for name in ("theta_edges_deg", "phi_edges_deg"):
                    arrays[name] = numbers(key(r, name, where), f"{where}.{name}")
                if "projected_solid_angle_sr" in r:
                    arrays["projected_solid_angle_sr"] = numbers(
                        r["projected_solid_angle_sr"],
                        f"{where}.projected_solid_angle_sr",
                    )
                else:
                    t = np.radians(arrays["theta_edges_deg"])
                    dphi = 2.0 * math.pi / (len(arrays["phi_edges_deg"]) - 1)
                    arrays["projected_solid_angle_sr"] = (
                        0.5 * np.diff(np.sin(t) ** 2) * dphi
                    )
            arrays["side"].append(key(r, "side", where))
            for name in _PATCH_ARRAYS:
                rows = checked(key(r, name, where), list, f"{where}.{name}", "a list")
                arrays[name].append(
                    [numbers(row, f"{where}.{name}[{i}]") for i, row in enumerate(rows)]
                )
            for name in _ROW_FLOATS:
                v = r.get(name, math.nan)
                arrays[name].append(math.nan if v is None else float(v))
            arrays["rays"].append(int(r.get("rays", instrument.get("rays", 0))))
            arrays["events"].append(int(r.get("events", 0)))
        return cls(leaf, instrument, **arrays)

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """The CSV of ``phyllo gonio``: one row per patch (reflection hemisphere,
        then transmission, for each row of the measurement), columns
        ``incidence_deg, side, wavelength_nm, hemisphere, theta_lo_deg, theta_hi_deg,
        phi_lo_deg, phi_hi_deg, bdf, bdf_se``. Returns the text; with ``path``, also
        writes it there as the CLI writes its ``--out`` (:meth:`save`)."""
        return super().to_csv(path)

    def plot(self, path: str | os.PathLike[str] | None = None, ax: Any = None) -> Any:
        """Draw the paper's Figure 7: BRDF (top) and BTDF (bottom) in the plane of
        incidence as polar curves, one per row, with +-2 standard error bands and the
        Lambertian level; with ``path`` (a ``.png``), also save it. See
        :func:`phyllo.plot.plot_gonio`; returns the Figure."""
        return super().plot(path, ax=ax)


def goniophotometer(
    leaf: Leaf,
    side: str | None = None,
    wavelength_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    incidence_deg: float | Sequence[float] | npt.ArrayLike | None = None,
    patches: tuple[int, int] | None = None,
    rays: int | None = None,
    seed: int | None = None,
    threads: int | None = None,
    source: str | None = None,
    azimuth_deg: float = 0.0,
) -> BDF:
    """Measure a leaf's BRDF and BTDF with the virtual goniophotometer (spec 3.2).

    Parameters
    ----------
    leaf
        The :class:`~phyllo.Leaf`.
    side
        The side facing the light: ``"adaxial"`` (default), ``"abaxial"`` or
        ``"both"``.
    wavelength_nm
        Wavelength(s), nm: a number or a 1-D sequence (default 550).
    incidence_deg
        Angle(s) of incidence from the normal, degrees, each in [0, 90); default the
        paper's Figure 7, 15, 30 and 45.
    patches
        ``(theta, phi)``: polar bands over the whole sphere (even; half per
        hemisphere) and azimuth bins; default the paper's ``(20, 40)``.
    rays
        Rays per side, wavelength and incidence (default 10**6; the paper's Figure
        7: 10**7).
    seed
        Seed of every random stream (default 0); the same seed gives the same
        numbers whatever the thread count.
    threads
        Worker threads; default all cores.
    source
        ``"collimated"`` (default) or ``"disk"`` (the spectrophotometer's emitter).
    azimuth_deg
        Azimuth of the source, degrees.

    Returns
    -------
    BDF
        One row per (side, wavelength, incidence): with one side and one wavelength,
        ``brdf`` has shape ``(len(incidence_deg), theta / 2, phi)``.

    Raises
    ------
    ValueError
        For any bad value, with one line naming the field, the value and what is
        allowed.
    KeyboardInterrupt
        On Ctrl-C (the run stops within one block of rays).
    """
    raw = _phyllo.measure_bdf(
        leaf,
        side=side,
        wavelength_nm=wavelength_nm,
        incidence_deg=incidence_deg,
        patches=patches,
        rays=rays,
        seed=seed,
        threads=threads,
        source=source,
        azimuth_deg=azimuth_deg,
    )
    leaf_d = raw.pop("leaf")
    inst = raw.pop("instrument")
    return BDF(leaf_d, inst, **raw)
