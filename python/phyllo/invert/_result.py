"""The result of an inversion (:class:`Inversion`): the fitted leaf, its free
parameters with standard deviations and correlations, the derived per-area contents,
the fitted spectrum beside the measured one, the RMS per band, and their JSON, CSV,
TOML and figure."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._utils import OutputFile, csv_table, figure, number_texts, png_bytes
from phyllo.measured import MeasuredFaces, MeasuredSpectrum

#: The bands of :attr:`Inversion.rms_bands`, nm (ends included).
BANDS = {
    "400-700": (400.0, 700.0),
    "700-1300": (700.0, 1300.0),
    "1300-2500": (1300.0, 2500.0),
    "all": (0.0, math.inf),
}

#: Columns of the per-wavelength CSV of one inversion.
CSV_COLUMNS = (
    "side",
    "wavelength_nm",
    "measured_reflectance",
    "reflectance",
    "measured_transmittance",
    "transmittance",
)


def _rms(
    model: np.ndarray, measured: np.ndarray | None, sel: np.ndarray
) -> float | None:
    if measured is None or not sel.any():
        return None
    d = model[sel] - measured[sel]
    return float(np.sqrt(np.mean(d * d)))


def _rms_faces(
    pairs: list[tuple[np.ndarray, np.ndarray | None]], sel: np.ndarray
) -> float | None:
    """The RMS of model minus measured over every face measured (``None``: none)."""
    d = [m[sel] - x[sel] for m, x in pairs if x is not None]
    if not d or not sel.any():
        return None
    a = np.concatenate(d)
    return float(np.sqrt(np.mean(a * a)))


def _num(v: Any) -> Any:
    """A JSON number (``None`` for NaN or missing)."""
    if v is None:
        return None
    v = float(v)
    return None if not math.isfinite(v) else v


def leaf_toml(leaf: _phyllo.Leaf) -> str:
    """A leaf file (TOML) of ``leaf``: ``phyllo spectrum --leaf`` reads it back to
    the same leaf."""
    lines = []
    for k, v in leaf.to_dict().items():
        if isinstance(v, bool):
            text = "true" if v else "false"
        elif isinstance(v, str):
            text = json.dumps(v)
        else:
            text = repr(float(v))
        lines.append(f"{k} = {text}")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, eq=False)
class Inversion:
    """One inversion's result.

    ``leaf`` the fitted leaf (a complete :class:`phyllo.Leaf`); ``free`` the free
    keys, ``values`` and ``uncertainty`` (one standard deviation, same units) by key,
    ``correlation`` (free x free); ``derived`` the per-area contents in PROSPECT's
    units; ``measured`` the :class:`~phyllo.measured.MeasuredSpectrum` fitted,
    ``reflectance``/``transmittance`` the fitted spectrum at its wavelengths;
    ``rms_bands`` the RMS of model minus measurement per band (``None`` where not
    measured); ``evaluations`` the spectra solved (look-up table, steps and
    Jacobians) and ``seconds`` the time; ``sigma`` the residual noise used for the
    uncertainty; ``status``/``message`` of the optimiser.

    Every face fitted: ``faces`` (:class:`~phyllo.measured.MeasuredFaces`),
    ``face_reflectance``/``face_transmittance`` (side -> fitted array) and
    ``rms_sides`` (side -> RMS of R and T); ``measured``, ``reflectance`` and
    ``transmittance`` are the first face's (adaxial where it was fitted), and
    ``rms``/``rms_bands`` are over every face fitted.
    """

    leaf: _phyllo.Leaf
    free: tuple[str, ...]
    values: Mapping[str, float]
    uncertainty: Mapping[str, float]
    correlation: npt.NDArray[np.float64]
    derived: Mapping[str, float | None]
    faces: MeasuredFaces
    face_reflectance: Mapping[str, npt.NDArray[np.float64]]
    face_transmittance: Mapping[str, npt.NDArray[np.float64]]
    evaluations: int
    seconds: float
    sigma: float
    status: int
    message: str

    @property
    def measured(self) -> MeasuredSpectrum:
        """The first face fitted."""
        return self.faces.faces[0]

    @property
    def reflectance(self) -> npt.NDArray[np.float64]:
        """The fitted reflectance of the first face fitted."""
        return self.face_reflectance[self.measured.side]

    @property
    def transmittance(self) -> npt.NDArray[np.float64]:
        """The fitted transmittance of the first face fitted."""
        return self.face_transmittance[self.measured.side]

    def _fitted(self, q: str) -> Mapping[str, npt.NDArray[np.float64]]:
        """Each face's fitted ``q`` (``"reflectance"`` or ``"transmittance"``)."""
        return self.face_reflectance if q == "reflectance" else self.face_transmittance

    def _pairs(self, q: str) -> list[tuple[np.ndarray, np.ndarray | None]]:
        return [(self._fitted(q)[f.side], getattr(f, q)) for f in self.faces.faces]

    @property
    def side(self) -> str:
        """The face fitted, or ``"both"``."""
        return self.faces.side

    @property
    def rms_sides(self) -> dict[str, dict[str, float | None]]:
        """Each fitted face's all-band RMS of R and T (``None`` where not measured)."""
        out = {}
        for f in self.faces.faces:
            sel = np.ones(len(f.wavelength_nm), dtype=bool)
            out[f.side] = {
                "reflectance": _rms(self.face_reflectance[f.side], f.reflectance, sel),
                "transmittance": _rms(
                    self.face_transmittance[f.side], f.transmittance, sel
                ),
            }
        return out

    @property
    def name(self) -> str:
        return self.measured.name

    @property
    def rms_bands(self) -> dict[str, dict[str, float | None]]:
        w = self.measured.wavelength_nm
        out = {}
        for band, (a, b) in BANDS.items():
            sel = (w >= a) & (w <= b)
            out[band] = {
                "reflectance": _rms_faces(self._pairs("reflectance"), sel),
                "transmittance": _rms_faces(self._pairs("transmittance"), sel),
            }
        return out

    @property
    def rms(self) -> dict[str, float | None]:
        """All-band RMS of R and T over every face fitted (``None`` where not
        measured)."""
        return self.rms_bands["all"]

    def __repr__(self) -> str:
        fitted = ", ".join(
            f"{k}={self.values[k]:.4g}+-{self.uncertainty[k]:.2g}" for k in self.free
        )
        return f"<Inversion {self.leaf.model} {self.name}: {fitted}>"

    def to_json(self) -> dict[str, Any]:
        """The command line's JSON object."""

        def values(a: Any) -> Any:
            return None if a is None else [_num(v) for v in a]

        return {
            "name": self.name,
            "leaf": self.leaf.to_dict(),
            "free": list(self.free),
            "values": {k: _num(self.values[k]) for k in self.free},
            "uncertainty": {k: _num(self.uncertainty[k]) for k in self.free},
            "correlation": [[_num(v) for v in row] for row in self.correlation],
            "derived": {k: _num(v) for k, v in self.derived.items()},
            "rms": self.rms,
            "rms_sides": self.rms_sides,
            "rms_bands": self.rms_bands,
            "results": [
                {
                    "side": m.side,
                    "wavelength_nm": values(m.wavelength_nm),
                    "measured_reflectance": values(m.reflectance),
                    "reflectance": values(self.face_reflectance[m.side]),
                    "measured_transmittance": values(m.transmittance),
                    "transmittance": values(self.face_transmittance[m.side]),
                }
                for m in self.faces.faces
            ],
            "sigma": _num(self.sigma),
            "status": self.status,
            "message": self.message,
            "evaluations": self.evaluations,
            "seconds": self.seconds,
        }

    def to_text(self, fmt: str = "json") -> str:
        """``"json"``: :meth:`to_json` on one line; ``"csv"``: one row per
        wavelength (:data:`CSV_COLUMNS`; a quantity not measured is left empty)."""
        if fmt == "json":
            return json.dumps(self.to_json(), allow_nan=False) + "\n"
        if fmt != "csv":
            raise bad_input(f"invalid format: {fmt!r} (allowed: csv, json)")
        cols: dict[str, list[Any]] = {c: [] for c in CSV_COLUMNS}
        for m in self.faces.faces:
            n = len(m.wavelength_nm)
            cols["side"] += [m.side] * n
            cols["wavelength_nm"] += list(m.wavelength_nm)
            for q, fitted in (
                ("reflectance", self.face_reflectance[m.side]),
                ("transmittance", self.face_transmittance[m.side]),
            ):
                measured = getattr(m, q)
                cols[f"measured_{q}"] += (
                    [""] * n if measured is None else list(measured)
                )
                cols[q] += [""] * n if measured is None else list(fitted)
        return csv_table(cols)

    def summary_row(self) -> dict[str, Any]:
        """One CSV row of a batch: the name, each free value and its standard
        deviation, the derived contents, the all-band RMS, evaluations, seconds."""
        row: dict[str, Any] = {"name": self.name, "side": self.side}
        for k in self.free:
            row[k] = self.values[k]
            row[f"{k}_sd"] = self.uncertainty[k]
        for k, v in self.derived.items():
            row[f"derived_{k}"] = math.nan if v is None else v
        for q in ("reflectance", "transmittance"):
            v = self.rms[q]
            row[f"rms_{q}"] = math.nan if v is None else v
        if len(self.faces.faces) > 1:
            for side, rms in self.rms_sides.items():
                for q in ("reflectance", "transmittance"):
                    v = rms[q]
                    row[f"rms_{side}_{q}"] = math.nan if v is None else v
        row["evaluations"] = self.evaluations
        row["seconds"] = self.seconds
        return row

    def leaf_toml(self) -> str:
        """The fitted leaf as a leaf file (TOML)."""
        return leaf_toml(self.leaf)

    def save_leaf(self, path: str | os.PathLike[str]) -> None:
        """Write the fitted leaf file (atomically)."""
        OutputFile("path", path).write(self.leaf_toml().encode())

    def figure(self, offscreen: bool = True) -> Any:
        """Measured and fitted spectra (top) and their residuals (bottom)."""
        fig, (ax, res) = figure(
            offscreen, 2, 1, (8.0, 6.0), sharex=True, height_ratios=(3, 1)
        )
        two = len(self.faces.faces) > 1
        for m in self.faces.faces:
            w = m.wavelength_nm
            ls = "-" if m.side == "adaxial" else ":"
            face = f"{m.side} " if two else ""
            for q, colour, dark in (
                (
                    "reflectance",
                    "tab:green" if m.side == "adaxial" else "tab:olive",
                    "black",
                ),
                (
                    "transmittance",
                    "tab:blue" if m.side == "adaxial" else "tab:purple",
                    "dimgrey",
                ),
            ):
                measured = getattr(m, q)
                if measured is None:
                    continue
                fitted = self._fitted(q)[m.side]
                ax.plot(
                    w,
                    measured,
                    color=dark,
                    lw=0.8,
                    ls="--" if m.side == "adaxial" else "-.",
                    label=f"measured {face}{q[0].upper()}",
                )
                rms = self.rms_sides[m.side][q]
                ax.plot(
                    w,
                    fitted,
                    color=colour,
                    lw=1.2,
                    ls=ls,
                    label=f"fitted {face}{q[0].upper()} (RMS {rms:.4f})",
                )
                res.plot(w, fitted - measured, color=colour, lw=0.8, ls=ls)
        res.axhline(0.0, color="grey", lw=0.5)
        ax.set_ylabel("fraction")
        res.set_ylabel("fitted - measured")
        res.set_xlabel("wavelength (nm)")
        ax.set_title(
            f"{self.name}: {self.leaf.model} fitted ({', '.join(self.free)})",
            fontsize=9,
        )
        ax.legend(fontsize=8)
        return fig

    def plot(self, path: str | os.PathLike[str] | None = None) -> Any:
        """Draw :meth:`figure`; to a PNG file if ``path`` is given."""
        if path is None:
            return self.figure(offscreen=False)
        out = OutputFile("path", path, ".png")
        out.write(png_bytes(self.figure(offscreen=True)))
        return None


def summary_csv(results: list[Inversion]) -> str:
    """One CSV row per inversion (:meth:`Inversion.summary_row`); the columns of
    the first, others' free keys added in order."""
    rows = [r.summary_row() for r in results]
    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row if k not in keys)
    columns: dict[str, Any] = {}
    for k in keys:
        vals = [row.get(k, math.nan) for row in rows]
        if all(isinstance(v, str) for v in vals):
            columns[k] = vals
        else:
            nums = [math.nan if isinstance(v, str) else float(v) for v in vals]
            texts = number_texts(nums)
            columns[k] = ["" if math.isnan(v) else x for v, x in zip(nums, texts)]
    return csv_table(columns)
