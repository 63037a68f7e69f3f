"""Type stubs of the compiled extension ``phyllo._phyllo`` (crates/phyllo-py)."""

from collections.abc import Sequence
from os import PathLike
from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str
MODELS: list[str]
"""The model names phyllo knows: ``"abm97"``, ``"abm97-reduced"``, ``"abmb"``,
``"abmu"``."""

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
    ``abmb`` / ``abmu`` (400-2500 nm): ``thickness_m`` (m, > 0),
    ``mesophyll_fraction`` (in (0, 1]), ``chlorophyll_a_g_cm3``,
    ``chlorophyll_b_g_cm3``, ``carotenoids_g_cm3``, ``protein_g_cm3``,
    ``cellulose_g_cm3``, ``lignin_g_cm3`` (g/cm^3, >= 0), ``cuticle_undulations``,
    ``epidermis_cell_caps``, ``palisade_cell_caps`` (``abmb`` only),
    ``spongy_cell_caps`` (lobe exponents, >= 0), ``sieve`` (bool, default True).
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
    def from_file(path: str | PathLike[str], model: str | None = None) -> Leaf:
        """Read a leaf file (``OSError`` if it cannot be read; ``ValueError`` naming
        the file if it is not UTF-8 text or not a leaf): TOML with a ``model`` key,
        or a reference ABM-B/ABM-U JSON sample file with ``model="abmb"`` or
        ``"abmu"`` (for ``"abmu"`` the file's palisade ratio is ignored)."""
    def replace(self, **changes: float | str | None) -> Leaf:
        """The same leaf with some parameters changed; ``None`` removes one."""
    @property
    def model(self) -> str:
        """The model's name: ``"abm97"``, ``"abm97-reduced"``, ``"abmb"`` or ``"abmu"``."""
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
    side: Literal["adaxial", "abaxial", "both"] | None = None,
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | str | None = None,
    incidence_deg: float | None = None,
    source: Literal["disk", "collimated"] | None = None,
    rays: int | None = None,
    tolerance: float | None = None,
    seed: int | None = None,
    threads: int | None = None,
    estimator: Literal["analog", "white", "exact"] | None = None,
    roulette: bool | np.bool_ | None = None,
    grid: int | None = None,
) -> _Measurement:
    """The spectrophotometer's raw result; ``phyllo.spectrum`` wraps it. ``None``
    takes the core's default; the core refuses options that would do nothing."""

def format_result(
    kind: Literal["spectrum", "bdf", "interactions"],
    result: dict[str, Any],
    format: Literal["csv", "json"],
) -> str:
    """The command line's text of a result ``{"leaf", "instrument", "results"}`` in
    the JSON layout of ``phyllo spectrum`` / ``gonio`` / ``interactions`` (numpy
    arrays allowed inside): CSV, or JSON indented with a final newline."""

def parameters(model: str) -> list[dict[str, Any]]:
    """The numeric parameters of ``model`` (``"abm97"``, ``"abm97-reduced"``,
    ``"abmb"``, ``"abmu"``): dicts ``{"key", "meaning", "unit", "min",
    "min_inclusive", "max", "optional"}``, the ranges a leaf is validated against."""

def format_numbers(values: npt.ArrayLike | float) -> list[str]:
    """Numbers as the core's CSV writers write them: the shortest text that reads back
    exactly, never in exponent form."""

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
    side: Literal["adaxial", "abaxial", "both"] | None = None,
    incidence_deg: float = 8.0,
    source: Literal["disk", "collimated"] | None = None,
    rays: int | None = None,
    seed: int | None = None,
    threads: int | None = None,
) -> PathSet:
    """Walk once for ``PathSet.spectrum``; ``phyllo.walk`` wraps it."""

class Prepared:
    """A leaf's exact-solver geometry, prepared once; ``phyllo.prepare`` makes it."""

    @property
    def leaf(self) -> Leaf:
        """The leaf the geometry was prepared from."""
    @property
    def sides(self) -> list[str]:
        """The sides solved, in order."""
    @property
    def wavelengths_nm(self) -> npt.NDArray[np.float64]:
        """The wavelengths, nm."""
    @property
    def grid(self) -> int:
        """The finest grid's cell count."""
    @property
    def tabulated(self) -> bool:
        """Whether spectra come from the optical-depth table (``table=True``)."""
    def spectrum(self, leaf: Leaf | None = None) -> _Measurement:
        """The exact spectrum of ``leaf`` (default the prepared one), which must have
        the prepared geometry (absorbers and thicknesses free)."""
    def spectra(self, leaves: Sequence[Leaf]) -> dict[str, Any]:
        """The exact spectra of many leaves in parallel, as arrays of shape
        ``(leaves, sides, wavelengths)``."""

def prepare(
    leaf: Leaf,
    side: Literal["adaxial", "abaxial", "both"] | None = None,
    incidence_deg: float = 8.0,
    source: Literal["disk", "collimated"] | None = None,
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    grid: int | None = None,
    threads: int | None = None,
    table: bool = False,
) -> Prepared:
    """Prepare the exact solver's geometry once; ``phyllo.prepare`` wraps it."""

class _BdfMeasurement(TypedDict):
    leaf: dict[str, Any]
    instrument: dict[str, Any]
    side: list[Literal["adaxial", "abaxial"]]
    wavelength_nm: npt.NDArray[np.float64]
    incidence_deg: npt.NDArray[np.float64]
    theta_edges_deg: npt.NDArray[np.float64]
    phi_edges_deg: npt.NDArray[np.float64]
    projected_solid_angle_sr: npt.NDArray[np.float64]
    brdf: npt.NDArray[np.float64]
    brdf_se: npt.NDArray[np.float64]
    btdf: npt.NDArray[np.float64]
    btdf_se: npt.NDArray[np.float64]
    reflectance: npt.NDArray[np.float64]
    reflectance_se: npt.NDArray[np.float64]
    transmittance: npt.NDArray[np.float64]
    transmittance_se: npt.NDArray[np.float64]
    absorptance: npt.NDArray[np.float64]
    rays: npt.NDArray[np.int64]
    events: npt.NDArray[np.int64]

def measure_bdf(
    leaf: Leaf,
    side: Literal["adaxial", "abaxial", "both"] | None = None,
    wavelength_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    incidence_deg: float | Sequence[float] | npt.ArrayLike | None = None,
    patches: tuple[int, int] | Sequence[int] | None = None,
    rays: int | None = None,
    seed: int | None = None,
    threads: int | None = None,
    source: Literal["disk", "collimated"] | None = None,
    azimuth_deg: float = 0.0,
) -> _BdfMeasurement:
    """The goniophotometer's raw result; ``phyllo.goniophotometer`` wraps it."""

class _InteractionsMeasurement(TypedDict):
    leaf: dict[str, Any]
    instrument: dict[str, Any]
    side: list[Literal["adaxial", "abaxial"]]
    wavelength_nm: npt.NDArray[np.float64]
    counts: npt.NDArray[np.int64]
    overflow: npt.NDArray[np.int64]
    mean: npt.NDArray[np.float64]
    mean_se: npt.NDArray[np.float64]
    mode: npt.NDArray[np.int64]
    max_seen: npt.NDArray[np.int64]
    reflected: npt.NDArray[np.float64]
    reflected_se: npt.NDArray[np.float64]
    transmitted: npt.NDArray[np.float64]
    transmitted_se: npt.NDArray[np.float64]
    absorbed: npt.NDArray[np.float64]
    absorbed_se: npt.NDArray[np.float64]

def measure_interactions(
    leaf: Leaf,
    side: Literal["adaxial", "abaxial", "both"] | None = None,
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    rays: int | None = None,
    max_events: int = 50,
    incidence_deg: float = 8.0,
    source: Literal["disk", "collimated"] | None = None,
    seed: int | None = None,
    threads: int | None = None,
) -> _InteractionsMeasurement:
    """The interaction histograms' raw result; ``phyllo.interactions`` wraps it."""

class BsdfSampler:
    """The walk as a BSDF sampler; ``phyllo.Bsdf`` wraps it."""

    def __init__(self, leaf: Leaf) -> None: ...
    @property
    def wavelength_range_nm(self) -> tuple[float, float]: ...
    @property
    def reuses_paths(self) -> bool: ...
    def sample(
        self,
        wi: npt.NDArray[np.float64],
        wavelengths_nm: npt.NDArray[np.float64],
        k: int,
        seed: int | None = None,
        keys: npt.NDArray[np.uint64] | None = None,
        roulette: bool | np.bool_ | None = None,
        threads: int | None = None,
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
    ]:
        """Flat ``(wo, weight, is_transmission, absorbed)``."""

class BsdfTableData:
    """The tabulated BSDF; ``phyllo.BsdfTable`` holds its arrays."""

    @staticmethod
    def build(
        leaf: Leaf,
        wavelengths_nm: Sequence[float] | None = None,
        incidence_deg: Sequence[float] | None = None,
        patches: str | None = None,
        rays: int | None = None,
        seed: int | None = None,
        threads: int | None = None,
    ) -> BsdfTableData: ...
    @staticmethod
    def from_arrays(
        wavelengths_nm: Sequence[float],
        incidence_deg: Sequence[float],
        theta_bands: int,
        phi_bins: int,
        brdf: Sequence[float],
        btdf: Sequence[float],
        pdf_reflect: Sequence[float],
        pdf_transmit: Sequence[float],
        reflectance: Sequence[float],
        transmittance: Sequence[float],
        rays: int,
        seed: int,
    ) -> BsdfTableData: ...
    @staticmethod
    def integration_weights_sr(
        theta_bands: int, phi_bins: int
    ) -> npt.NDArray[np.float64]: ...
    def arrays(self) -> dict[str, Any]: ...
    def eval(
        self,
        wi: npt.NDArray[np.float64],
        wo: npt.NDArray[np.float64],
        wavelengths_nm: npt.NDArray[np.float64],
        k: int,
    ) -> npt.NDArray[np.float64]: ...
    def pdf(
        self, wi: npt.NDArray[np.float64], wo: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]: ...
