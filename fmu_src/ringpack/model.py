"""Ring-pack model: frozen parameter dataclasses, SI inside (physics.md §1–§11).

A :class:`PackModel` is built once -- from a TOML file by
:func:`ringpack.model_io.load_model`, or with scalar overrides by
:func:`ringpack.model_overrides.apply_overrides` -- and never mutated.  Every
dataclass validates itself when built; a value out of range raises
:class:`RangeError` (a :class:`~ringpack.errors.ModelFileError`) that carries
the key, the value and the range, so the file reader can restate it in the
file's own key spelling and units.

The allowed ranges live in one table, :data:`ringpack.model_limits.LIMITS`
(SI), keyed ``section.field``; ranges that depend on other fields (barrel
radius, ν100 < ν40, ring order, liner cell size) are checked where both values
are known.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

from ringpack.errors import InputError, ModelFileError
from ringpack.model_limits import (CAVITATION_MODELS, EVAPORATION_MODELS, FILM_MODELS, GAS_MODELS, LIMITS,
                                   SUPPLY_MODES, Limit, RangeError, check)
from ringpack.profile import SHAPES, BarrelProfile, TabulatedProfile

__all__ = ["CAVITATION_MODELS", "FILM_MODELS", "SUPPLY_MODES", "GAS_MODELS", "EVAPORATION_MODELS", "LIMITS", "Limit",
           "RangeError", "check",
           "make_barrel",
           "CrankGeometry", "RingSpec", "OilSpec", "SurfaceSpec", "ContactSpec", "LinerSpec",
           "QuillSpec", "GasSpec", "EvaporationSpec", "NumericsSpec", "PackModel"]

Profile = Union[BarrelProfile, TabulatedProfile]


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)


def make_barrel(width: float, radius: float, xh0: float, shape: str = "circular") -> BarrelProfile:
    """Validated :class:`BarrelProfile`; radius must exceed max(xh0, 1−xh0)·width.

    Parameters
    ----------
    width : float
        Ring width l0. [m]
    radius : float
        Barrel radius of curvature r. [m]
    xh0 : float
        Position of the profile minimum, fraction of the width. [-]
    shape : str
        ``"circular"`` or ``"parabolic"``.
    """
    width = check("ring.width", width)
    xh0 = check("ring.xh0", xh0)
    reach = max(xh0, 1.0 - xh0, 0.5) * width
    radius = check("ring.radius", radius, Limit(reach, LIMITS["ring.radius"].hi, "m", lo_open=True),
                   note="must exceed the distance from the minimum to the farther edge, "
                        "max(xh0, 1 - xh0)*width, and half the width")
    if shape not in SHAPES:
        raise ModelFileError(f"ring.shape = {shape!r} is not one of {tuple(SHAPES)}")
    try:
        return BarrelProfile(width, radius, xh0, shape)
    except InputError as exc:
        raise ModelFileError(f"ring profile: {exc}") from None


@dataclass(frozen=True)
class CrankGeometry:
    """Bore and crosshead crank geometry.

    Parameters
    ----------
    bore : float
        Cylinder bore D. [m]
    crank_radius : float
        Crank radius R = S/2. [m]
    rod_length : float
        Connecting-rod length L > R. [m]
    """

    bore: float
    crank_radius: float
    rod_length: float

    def __post_init__(self):
        for name in ("bore", "crank_radius", "rod_length"):
            _set(self, name, check(f"geometry.{name}", getattr(self, name)))
        check("geometry.rod_length", self.rod_length,
              Limit(self.crank_radius, LIMITS["geometry.rod_length"].hi, "m", lo_open=True),
              note="the rod must be longer than the crank radius")

    @property
    def stroke(self) -> float:
        """Stroke S = 2R. [m]"""
        return 2.0 * self.crank_radius


@dataclass(frozen=True)
class RingSpec:
    """One ring of the pack.

    Parameters
    ----------
    name : str
        Label, e.g. ``"top"``.
    profile : BarrelProfile or TabulatedProfile
        Running-face profile; ``profile.width`` is the ring width l0. [m]
    p_spring : float
        Elastic spring pressure p_sp on the running face. [Pa]
    offset : float
        Distance of the ring's top edge below the piston-crown reference z_k. [m]
    pressure_drop : float
        PD_k, relative drop of gas pressure across this ring (ignored for the last ring). [-]
    groove_clearance : float
        How far the ring can move away from the liner before its back meets the
        groove root: the film of a collapsed ring (physics.md §5); also the
        depth of the gas space behind the ring in the gas network. [m]
    end_gap : float
        Closed (running) end gap g of the ring; with the land clearance the
        flow area of the gap in the gas network (``[gas] model = "network"``;
        ignored by the pressure drops). Default 2 mm: an assumption for a
        500 mm bore (no source; docs/physics.md, "The gas between the rings"). [m]

    Notes
    -----
    From a tangential (closing) force: :math:`p_{sp} = 2 F_{tan} / (D l_0)` [thesis §1.4].
    """

    name: str
    profile: Profile
    p_spring: float
    offset: float = 0.0
    pressure_drop: float = 0.0
    groove_clearance: float = 0.2e-3
    end_gap: float = 2.0e-3

    def __post_init__(self):
        if not isinstance(self.profile, (BarrelProfile, TabulatedProfile)):
            raise ModelFileError(f"ring.profile must be a BarrelProfile or TabulatedProfile, "
                                 f"got {type(self.profile).__name__}")
        check("ring.width", self.profile.width)
        for name in ("p_spring", "offset", "pressure_drop", "groove_clearance", "end_gap"):
            _set(self, name, check(f"ring.{name}", getattr(self, name)))

    @property
    def width(self) -> float:
        """Ring width l0. [m]"""
        return self.profile.width


@dataclass(frozen=True)
class OilSpec:
    """Lubricant.

    Parameters
    ----------
    nu40, nu100 : float
        Kinematic viscosity at 40 °C and 100 °C, ν40 > ν100. [m²/s]
    density : float
        Density ρ (η = ρν). [kg/m³]
    eta_fixed : float
        Constant dynamic viscosity; 0 selects Walther from nu40/nu100 (physics.md §9). [Pa s]
    """

    nu40: float
    nu100: float
    density: float
    eta_fixed: float = 0.0

    def __post_init__(self):
        for name in ("nu40", "nu100", "density", "eta_fixed"):
            _set(self, name, check(f"oil.{name}", getattr(self, name)))
        check("oil.nu40", self.nu40, Limit(self.nu100, LIMITS["oil.nu40"].hi, "m2/s", lo_open=True),
              note="oil.nu40 must exceed oil.nu100")


@dataclass(frozen=True)
class SurfaceSpec:
    """Roughness of ring and liner (Patir–Cheng, Greenwood–Tripp).

    Parameters
    ----------
    sigma_ring, sigma_liner : float
        RMS roughness of each surface (thesis: σ = 1.1 Ra). [m]
    flow_factors : bool
        Use the Patir–Cheng flow and shear factors; False = smooth Reynolds.

    Notes
    -----
    .. math:: \\sigma = \\sqrt{\\sigma_r^2 + \\sigma_l^2}, \\qquad
              V_r = (\\sigma_l^2 - \\sigma_r^2)/\\sigma^2
    """

    sigma_ring: float
    sigma_liner: float
    flow_factors: bool = True

    def __post_init__(self):
        for name in ("sigma_ring", "sigma_liner"):
            _set(self, name, check(f"surface.{name}", getattr(self, name)))
        check("surface.sigma", self.sigma, note="the composite roughness must be > 0")
        _set(self, "flow_factors", bool(self.flow_factors))

    @property
    def sigma(self) -> float:
        """Composite roughness σ. [m]"""
        return math.hypot(self.sigma_ring, self.sigma_liner)

    @property
    def variance_ratio(self) -> float:
        """Variance ratio of the moving surface (the liner) V_r. [-]"""
        return (self.sigma_liner ** 2 - self.sigma_ring ** 2) / self.sigma ** 2


@dataclass(frozen=True)
class ContactSpec:
    """Greenwood–Tripp asperity contact and boundary friction (physics.md §7).

    Parameters
    ----------
    eta_beta_sigma : float
        Roughness parameter η_a β σ (0 switches contact off). [-]
    sigma_over_beta : float
        σ/β. [-]
    E_ring, E_liner : float
        Young's moduli. [Pa]
    nu_ring, nu_liner : float
        Poisson's ratios. [-]
    mu_s : float
        Boundary friction coefficient. [-]
    tau0 : float
        Shear strength of the boundary film (F'_f = μs W' + τ0 A'). [Pa]

    Notes
    -----
    .. math:: E' = 2 / ((1 - \\nu_1^2)/E_1 + (1 - \\nu_2^2)/E_2)

    References
    ----------
    Greenwood & Tripp, Proc IMechE 185 (1970); thesis §1.6.2.
    """

    eta_beta_sigma: float = 0.05
    sigma_over_beta: float = 1e-4
    E_ring: float = 120e9
    nu_ring: float = 0.26
    E_liner: float = 120e9
    nu_liner: float = 0.26
    mu_s: float = 0.16
    tau0: float = 2e6

    def __post_init__(self):
        for name in ("eta_beta_sigma", "sigma_over_beta", "E_ring", "nu_ring", "E_liner",
                     "nu_liner", "mu_s", "tau0"):
            _set(self, name, check(f"contact.{name}", getattr(self, name)))

    @property
    def E_composite(self) -> float:
        """Composite modulus E'. [Pa]"""
        return 2.0 / ((1.0 - self.nu_ring ** 2) / self.E_ring
                      + (1.0 - self.nu_liner ** 2) / self.E_liner)


@dataclass(frozen=True)
class LinerSpec:
    """Liner oil film grid, initial film and default temperatures (physics.md §9–§10).

    Parameters
    ----------
    h_initial : float
        Initial flat liner film. [m]
    cell_size : float
        Liner grid cell, at most a quarter of the narrowest ring width. [m]
    n_samples : int
        Number M of fixed liner heights sampled for output. [-]
    T_top, T_bottom : float
        Liner temperature at the top / bottom of the stroke for runs without inputs. [K]
    supply : str
        Oil supply of each ring's leading edge, one of :data:`SUPPLY_MODES`:
        ``"film"`` (mass conserving: the ring takes the liner film it sweeps
        and starves when it is too thin) or ``"flooded"`` (the inlet stays at
        the leading edge whatever arrives, the thesis's Ch.2/Ch.3 cases; a
        flooded supply makes up what the liner lacks and takes what the ring
        does not pass, and the pack books it as ``V_supplied``).
    dead_centre_cells : bool
        Every ring edge's positions at the dead centres are cell edges, with
        graded cells around them down to ``cell_size/256`` (default; without,
        the cells are uniform and the throw-off depends on ``cell_size`` at first
        order: physics.md, "The liner cells at the dead centres").
    """

    h_initial: float
    cell_size: float
    n_samples: int = 32
    T_top: float = 353.15
    T_bottom: float = 353.15
    supply: str = "film"
    dead_centre_cells: bool = True

    def __post_init__(self):
        for name in ("h_initial", "cell_size", "T_top", "T_bottom"):
            _set(self, name, check(f"liner.{name}", getattr(self, name)))
        _set(self, "n_samples", check("liner.n_samples", self.n_samples, integer=True))
        if self.supply not in SUPPLY_MODES:
            raise ModelFileError(f"liner.supply = {self.supply!r} is not one of {SUPPLY_MODES}")


@dataclass(frozen=True)
class QuillSpec:
    """Cylinder-oil injection through quills (physics.md §10).

    Parameters
    ----------
    position : float
        Quill height I = y_I/S below TDC, in (0, 1). [-]
    width : float
        Base width w of the injected triangle. [m]
    volume_per_injection : float
        Injected volume V_inj, total over the bore (0 = no injection). [m³]
    cycles_per_injection : int
        Inject every n-th cycle, n >= 1. [-]
    timing : float
        Crank angle at the start of injection. [rad]
    duration : float
        Crank-angle duration of an injection. [rad]

    Notes
    -----
    Triangle peak :math:`h_{peak} = 2 V_{inj} / (\\pi D w)` centred at y_I = I S.
    """

    position: float = 0.2
    width: float = 0.01
    volume_per_injection: float = 0.0
    cycles_per_injection: int = 1
    timing: float = 0.0
    duration: float = math.radians(10.0)

    def __post_init__(self):
        for name in ("position", "width", "volume_per_injection", "timing", "duration"):
            _set(self, name, check(f"quill.{name}", getattr(self, name)))
        _set(self, "cycles_per_injection",
             check("quill.cycles_per_injection", self.cycles_per_injection, integer=True))


@dataclass(frozen=True)
class GasSpec:
    """Gas pressures (physics.md §11; the network: docs/physics.md, "The gas between the rings").

    Parameters
    ----------
    p_scav : float
        Default scavenge pressure below the pack, absolute. [Pa]
    land_pressure_from_inputs : bool
        True: inter-ring pressures are inputs; False: the ``model``'s.
    model : str
        One of :data:`GAS_MODELS`: ``"fractions"`` (the thesis's pressure drops
        PD_k, the default) or ``"network"`` (land volumes and end-gap orifices,
        :mod:`ringpack.gasnetwork`). Not ``"network"`` with inputs.
    discharge_coefficient : float
        C_d of the end gaps and the ring–liner path (network). Default 0.65:
        a sharp-edged short orifice, assumed. [-]
    land_clearance : float
        Radial clearance c between the piston lands and the liner: the lands'
        crevice volume and, times the end gap, the gap's flow area (network).
        Default 0.5 mm, assumed. [m]
    gamma : float
        Ratio of specific heats of the gas (network). Default 1.4 (air at the
        liner temperature). [-]
    """

    p_scav: float = 101325.0
    land_pressure_from_inputs: bool = False
    model: str = "fractions"
    discharge_coefficient: float = 0.65
    land_clearance: float = 0.5e-3
    gamma: float = 1.4

    def __post_init__(self):
        _set(self, "p_scav", check("gas.p_scav", self.p_scav))
        _set(self, "land_pressure_from_inputs", bool(self.land_pressure_from_inputs))
        for name in ("discharge_coefficient", "land_clearance", "gamma"):
            _set(self, name, check(f"gas.{name}", getattr(self, name)))
        if self.model not in GAS_MODELS:
            raise ModelFileError(f"gas.model = {self.model!r} is not one of {GAS_MODELS}")
        if self.model == "network" and self.land_pressure_from_inputs:
            raise ModelFileError('gas.model = "network" computes the land pressures: it excludes '
                                 "gas.land_pressure_from_inputs = true")


@dataclass(frozen=True)
class EvaporationSpec:
    """Oil the liner film loses by evaporation to the cylinder gas (:mod:`ringpack.evaporation`).

    The defaults are assumptions, not data of a named oil (docs/physics.md,
    "Oil lost by evaporation", gives how they were chosen and the sensitivity).

    Parameters
    ----------
    model : str
        One of :data:`EVAPORATION_MODELS`: ``"off"`` (the default, and every
        thesis study's: no evaporation, the results bit for bit as without
        this model) or ``"lumped"`` (one pseudo-component, Clausius–Clapeyron).
    mass_transfer_coefficient : float
        Gas-side mass-transfer coefficient k_g. Default 0.02 m/s: the
        Chilton–Colburn analogy from Woschni's heat-transfer coefficient over
        the 4T50ME-X's cycle at 75 % load (0.017 in the expansion, 0.048 in the
        scavenging), assumed constant. [m/s]
    molar_mass : float
        Molar mass M of the lumped oil. Default 0.55 kg/mol (an SAE 50 cylinder
        oil's base stocks, heavy neutral and bright stock), assumed. [kg/mol]
    boiling_point : float
        Normal boiling point T_b of the lumped oil. Default 793.15 K (520 °C,
        the middle of such an oil's boiling range), assumed. [K]
    enthalpy : float
        Enthalpy of vaporisation ΔH, constant. Default 95 kJ/mol (Kistiakowsky's
        rule at T_b, 73 kJ/mol, carried to the liner's 481 K by Watson's
        relation with T_c = 900 K, 123 kJ/mol: about their mean), assumed. [J/mol]
    """

    model: str = "off"
    mass_transfer_coefficient: float = 0.02
    molar_mass: float = 0.55
    boiling_point: float = 793.15
    enthalpy: float = 95e3

    def __post_init__(self):
        if not isinstance(self.model, str) or self.model not in EVAPORATION_MODELS:
            raise ModelFileError(f"evaporation.model = {self.model!r} is not one of {EVAPORATION_MODELS}")
        for name in ("mass_transfer_coefficient", "molar_mass", "boiling_point", "enthalpy"):
            _set(self, name, check(f"evaporation.{name}", getattr(self, name)))

    @property
    def on(self) -> bool:
        """True when the film evaporates (``model`` is not ``"off"``)."""
        return self.model != "off"


@dataclass(frozen=True)
class NumericsSpec:
    """Discretisation and solver settings.

    Parameters
    ----------
    nx : int
        Nodes across the wetted length, >= 10. [-]
    cavitation : str
        One of :data:`CAVITATION_MODELS`.
    p_sat : float
        Lubricant saturation pressure of the open-end condition, absolute. [Pa]
    max_step_angle : float
        Largest internal crank-angle step. [rad]
    max_step_time : float
        Largest internal time step (bounds steps at low or zero speed). [s]
    dead_centre_window : float
        Half-width of the crank-angle window around each dead centre (θ = kπ)
        in which steps are refined to ``dead_centre_step``; 0 turns it off. [rad]
    dead_centre_step : float
        Largest crank-angle step inside that window. [rad] The oil booked at
        a reversal (consumption at TDC, drain at BDC) is settled by the
        squeeze film and the regime switches of the last degrees before the
        dead centre; it converges only at about 0.125° there, while the rest
        of the stroke converges at 0.5° (docs/physics.md, Convergence).
    reversal_window : float
        Width of the crank-angle window just after each dead centre (in the
        direction of motion) in which steps are graded from ``reversal_step``;
        0 turns it off. [rad]
    reversal_step : float
        Largest crank-angle step at the dead centre. [rad] Whether the top
        ring's film lifts off the liner in the first degree after firing TDC
        decides the oil it loses at the next one (docs/physics.md, "Under the
        engine").
    reversal_step_ratio : float
        Growth of the largest step with the angle past the dead centre:
        ``max(reversal_step, reversal_step_ratio · offset)``. [-]
    switch_step : float
        Largest crank-angle step in which a ring changes between starved and
        fed (its inlet meeting the edge of the oil on the liner, or running
        out of it); 0 turns the location off. [rad] A part of a step in which
        any ring's starved flag changes is stepped again: the change located
        by bisection to within ``switch_step``, then steps doubling from it to
        the part's end (docs/physics.md, "Where the long-run friction gap
        comes from").
    thesis_mode : bool
        Reproduce the thesis: oil accumulated at inner faces is lost at reversal.
    h0_tol : float
        Not used: accepted so that model files which set it (``h0_tol_m``) still load. The force
        balance stops on its residual (``force_rtol``), the stricter test (the thesis's |Δh0| < 1e-9 m
        is met far below it: :mod:`ringpack.forcebalance`). [m]
    force_rtol : float
        Relative force-residual tolerance. [-]
    max_iterations : int
        Iteration cap of the force balance. [-]
    film : str
        One of :data:`FILM_MODELS`: ``"reynolds"`` (the thesis's quasi-steady
        film, the store under a ring a number) or ``"mass_conserving"`` (the
        film carries its content node by node, JFO in the Elrod–Adams form,
        :mod:`ringpack.masscons`, stepped by BDF2; Reynolds cavitation, not with
        ``thesis_mode``) or ``"mass_conserving_euler"`` (the same film by backward
        Euler at the step's midpoint speed: first order, as before 2026-12-24).
    """

    nx: int = 100
    cavitation: str = "reynolds"
    p_sat: float = 0.0
    max_step_angle: float = math.radians(0.5)
    max_step_time: float = 0.01
    dead_centre_window: float = math.radians(5.0)
    dead_centre_step: float = math.radians(0.125)
    reversal_window: float = math.radians(1.0)
    reversal_step: float = math.radians(1.0 / 1024.0)
    reversal_step_ratio: float = 1.0 / 16.0
    switch_step: float = 0.0
    thesis_mode: bool = False
    h0_tol: float = 1e-12
    force_rtol: float = 1e-9
    max_iterations: int = 60
    film: str = "reynolds"

    def __post_init__(self):
        _set(self, "nx", check("numerics.nx", self.nx, integer=True))
        _set(self, "max_iterations", check("numerics.max_iterations", self.max_iterations, integer=True))
        for name in ("p_sat", "max_step_angle", "max_step_time", "dead_centre_window", "dead_centre_step", "reversal_window",
                     "reversal_step", "reversal_step_ratio", "switch_step", "h0_tol",
                     "force_rtol"):
            _set(self, name, check(f"numerics.{name}", getattr(self, name)))
        if self.cavitation not in CAVITATION_MODELS:
            raise ModelFileError(f"numerics.cavitation = {self.cavitation!r} is not one of "
                                 f"{CAVITATION_MODELS}")
        _set(self, "thesis_mode", bool(self.thesis_mode))
        if self.film not in FILM_MODELS:
            raise ModelFileError(f"numerics.film = {self.film!r} is not one of {FILM_MODELS}")
        if self.film != "reynolds":
            if self.cavitation != "reynolds":
                raise ModelFileError(f"numerics.film = {self.film!r} takes the Reynolds cavitation condition "
                                     f"(JFO: the film ruptures at the lower gas pressure), not "
                                     f"numerics.cavitation = {self.cavitation!r}")
            if self.thesis_mode:
                raise ModelFileError(f"numerics.film = {self.film!r} is not the thesis's film: "
                                     "numerics.thesis_mode must be false")


@dataclass(frozen=True)
class PackModel:
    """A complete ring pack: geometry, rings (top first), oil, surfaces, liner, numerics.

    Checks that need several parts: rings do not overlap (z_{k+1} >= z_k + l0_k),
    the liner cell resolves the narrowest ring (Δy <= l0/4) and the injection
    triangle (w >= 2Δy), and the triangle fits in the stroke.
    """

    name: str
    source: str
    path: str
    geometry: CrankGeometry
    rings: tuple[RingSpec, ...]
    oil: OilSpec
    surface: SurfaceSpec
    contact: ContactSpec
    liner: LinerSpec
    quill: QuillSpec
    gas: GasSpec
    numerics: NumericsSpec
    evaporation: EvaporationSpec = EvaporationSpec()

    def __post_init__(self):
        _set(self, "rings", tuple(self.rings))
        if not isinstance(self.evaporation, EvaporationSpec):
            raise ModelFileError("a pack's evaporation must be an EvaporationSpec")
        if not self.rings or not all(isinstance(r, RingSpec) for r in self.rings):
            raise ModelFileError("a pack needs at least one ring (RingSpec)")
        for k in range(1, len(self.rings)):
            above, ring = self.rings[k - 1], self.rings[k]
            check(f"ring[{k + 1}].offset", ring.offset,
                  Limit(above.offset + above.width, LIMITS["ring.offset"].hi, "m"),
                  note=f"ring {k + 1} must start below the bottom edge of ring {k}")
        narrowest = min(r.width for r in self.rings)
        check("liner.cell_size", self.liner.cell_size,
              Limit(0.0, narrowest / 4.0 * (1.0 + 1e-9), "m", lo_open=True),
              note="at most a quarter of the narrowest ring width")
        check("quill.width", self.quill.width,
              Limit(2.0 * self.liner.cell_size, self.geometry.stroke, "m"),
              note="at least two liner cells and at most the stroke")

    @property
    def n_rings(self) -> int:
        """Number of rings N. [-]"""
        return len(self.rings)
