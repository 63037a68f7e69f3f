"""Type stubs of the compiled extension ``phyllo._phyllo`` (crates/phyllo-py)."""

from collections.abc import Sequence
from os import PathLike
from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str
MODELS: list[str]
"""The model names phyllo knows: ``"abm97"``, ``"abm97-reduced"``."""

class PresetInfo(TypedDict):
    name: str
    model: str
    source: str

class Leaf:
    """A leaf: a model and its parameters (see ``help(phyllo.Leaf)``).

    Keyword arguments are the keys of a TOML leaf file. ``abm97``: ``eta_c``
    (epidermis wall refractive index, >= 1), ``ob`` (epidermal cell oblateness,
    >= 0), ``eta_m`` (mesophyll wall refractive index, >= 1), ``chlorophyll_ug_cm2``
    (ug/cm^2, >= 0), ``mesophyll_thickness_cm`` (cm, > 0), ``eta_a`` (antidermal wall
    refractive index, >= 1; optional for ``abm97-reduced``), ``carotenoids_ug_cm2``
    (ug/cm^2, >= 0, default 0), ``chlorophyll_sac`` (``"npsg"`` or ``"prospect"``).
    Raises ``ValueError`` for a missing, unknown or out-of-range parameter.
    """

    def __init__(self, model: str = "abm97", **params: float | str | None) -> None: ...
    @staticmethod
    def preset(name: str) -> Leaf:
        """The leaf of a named preset (``phyllo.presets()``); ``ValueError`` if unknown."""
    @staticmethod
    def from_toml(text: str, source: str = "<string>") -> Leaf:
        """Parse a TOML leaf description; ``source`` names it in error messages."""
    @staticmethod
    def from_file(path: str | PathLike[str]) -> Leaf:
        """Read a TOML leaf file (``OSError`` if it cannot be read)."""
    def replace(self, **changes: float | str | None) -> Leaf:
        """The same leaf with some parameters changed; ``None`` removes one."""
    @property
    def model(self) -> str:
        """The model's name: ``"abm97"`` or ``"abm97-reduced"``."""
    @property
    def wavelength_range_nm(self) -> tuple[float, float]:
        """The range of wavelengths the model's data covers, nm."""
    def default_wavelengths_nm(self) -> npt.NDArray[np.float64]:
        """The default wavelength grid, nm (400-700 every 5 nm for ``abm97``)."""
    def to_dict(self) -> dict[str, Any]:
        """The parameters with the ``model`` key, as in a leaf file."""
    def __eq__(self, other: object) -> bool: ...
    def __getnewargs_ex__(self) -> tuple[tuple[str], dict[str, Any]]: ...

def presets() -> list[PresetInfo]:
    """Every preset phyllo ships: ``{"name", "model", "source"}``."""

def rays_for_tolerance(tolerance: float) -> int:
    """Rays bounding the 95% half-width of any fraction by ``tolerance`` (spec 3.1):
    ``ceil(1.96**2 / (4 * tolerance**2))``, 960,400 for 0.001."""

class _SideResult(TypedDict):
    side: Literal["adaxial", "abaxial"]
    wavelength_nm: npt.NDArray[np.float64]
    reflectance: npt.NDArray[np.float64]
    reflectance_se: npt.NDArray[np.float64]
    transmittance: npt.NDArray[np.float64]
    transmittance_se: npt.NDArray[np.float64]
    absorptance: npt.NDArray[np.float64]
    absorptance_se: npt.NDArray[np.float64]

class _Measurement(TypedDict):
    leaf: dict[str, Any]
    instrument: dict[str, Any]
    results: list[_SideResult]

def measure_spectrum(
    leaf: Leaf,
    side: Literal["adaxial", "abaxial", "both"] = "adaxial",
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    incidence_deg: float = 8.0,
    source: Literal["disk", "collimated"] = "disk",
    rays: int | None = None,
    tolerance: float = 0.001,
    seed: int = 0,
    threads: int | None = None,
    estimator: Literal["analog", "white"] | None = None,
    roulette: bool = True,
) -> _Measurement:
    """The spectrophotometer's raw result; ``phyllo.spectrum`` wraps it."""

class PathSet:
    """A reusable set of walks (spec 4.2); ``phyllo.walk`` makes it."""

    @property
    def leaf(self) -> Leaf:
        """The walked leaf."""
    @property
    def rays(self) -> int:
        """Rays walked per side."""
    @property
    def sides(self) -> list[str]:
        """The sides walked."""
    def spectrum(
        self,
        leaf: Leaf | None = None,
        wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    ) -> _Measurement:
        """Reflectance and transmittance of ``leaf`` (default the walked one; it may
        differ only in its absorption) from the stored walks."""

def walk(
    leaf: Leaf,
    side: Literal["adaxial", "abaxial", "both"] = "adaxial",
    incidence_deg: float = 8.0,
    source: Literal["disk", "collimated"] = "disk",
    rays: int = 1_000_000,
    seed: int = 0,
    threads: int | None = None,
) -> PathSet:
    """Walk once for ``PathSet.spectrum``; ``phyllo.walk`` wraps it."""
