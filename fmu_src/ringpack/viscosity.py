"""Lubricant viscosity from the Walther equation (physics.md §9).

``log10(log10(nu/cSt + 0.8)) = C1 - C2*log10(T/K)``, ``eta = rho*nu``, with C1
and C2 fitted through the kinematic viscosities at 40 °C and 100 °C.  The
density is taken constant (the thesis does the same).  A fixed dynamic
viscosity (``eta_fixed > 0``) reproduces the thesis cases, which used constant
viscosity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ringpack._jit import njit
from ringpack.errors import InputError, check_finite

__all__ = ["walther_fit", "walther_kinematic", "walther_dynamic", "Lubricant",
           "T40", "T100", "CST", "T_MIN", "T_MAX"]

CST = 1e-6          # 1 cSt in m²/s
T40 = 313.15        # 40 °C [K]
T100 = 373.15       # 100 °C [K]
T_MIN = 200.0       # lowest accepted temperature [K]
T_MAX = 800.0       # highest accepted temperature [K]


def _walther_w(nu: float) -> float:
    return math.log10(math.log10(nu / CST + 0.8))


def walther_fit(nu40: float, nu100: float) -> tuple[float, float]:
    """Walther constants through two kinematic viscosities.

    Parameters
    ----------
    nu40 : float
        Kinematic viscosity at 40 °C (313.15 K). [m²/s]
    nu100 : float
        Kinematic viscosity at 100 °C (373.15 K). [m²/s]

    Returns
    -------
    (C1, C2) : tuple of float
        Walther constants. [-]

    Notes
    -----
    .. math:: W(\\nu) = \\log_{10}\\log_{10}(\\nu/\\mathrm{cSt} + 0.8), \\quad
              C_2 = \\frac{W_{40} - W_{100}}{\\log_{10}T_{100} - \\log_{10}T_{40}}, \\quad
              C_1 = W_{40} + C_2 \\log_{10} T_{40}

    References
    ----------
    C. Walther, Erdöl und Teer 4 (1928); ASTM D341. H. T. Overgaard, PhD
    thesis, DTU (2018), §1.7.
    """
    nu40 = check_finite("nu40", nu40, "m2/s")
    nu100 = check_finite("nu100", nu100, "m2/s")
    if not nu40 > nu100 > 0.0:
        raise InputError(f"Walther fit needs nu40 > nu100 > 0, got nu40 = {nu40!r} m2/s, "
                         f"nu100 = {nu100!r} m2/s")
    w40, w100 = _walther_w(nu40), _walther_w(nu100)
    c2 = (w40 - w100) / (math.log10(T100) - math.log10(T40))
    c1 = w40 + c2 * math.log10(T40)
    return c1, c2


@njit
def walther_kinematic(T, C1, C2):
    """Kinematic viscosity from the Walther equation. [m²/s]

    Parameters
    ----------
    T : float
        Temperature. [K]
    C1, C2 : float
        Walther constants from :func:`walther_fit`. [-]

    Notes
    -----
    .. math:: \\nu = \\left(10^{10^{C_1 - C_2 \\log_{10} T}} - 0.8\\right)\\,\\mathrm{cSt}
    """
    return (10.0 ** (10.0 ** (C1 - C2 * math.log10(T))) - 0.8) * 1e-6


@njit
def walther_dynamic(T, C1, C2, density):
    """Dynamic viscosity eta = rho*nu from the Walther equation. [Pa s]

    Parameters
    ----------
    T : float
        Temperature. [K]
    C1, C2 : float
        Walther constants. [-]
    density : float
        Lubricant density. [kg/m³]
    """
    return density * walther_kinematic(T, C1, C2)


@dataclass(frozen=True)
class Lubricant:
    """Lubricant with Walther viscosity and constant density.

    Parameters
    ----------
    nu40 : float
        Kinematic viscosity at 40 °C. [m²/s]
    nu100 : float
        Kinematic viscosity at 100 °C, < nu40. [m²/s]
    density : float
        Density (taken constant). [kg/m³]
    eta_fixed : float
        Fixed dynamic viscosity overriding Walther when > 0. [Pa s]

    Attributes
    ----------
    C1, C2 : float
        Walther constants fitted at construction. [-]
    """

    nu40: float
    nu100: float
    density: float
    eta_fixed: float = 0.0
    C1: float = field(init=False)
    C2: float = field(init=False)

    def __post_init__(self):
        density = check_finite("lubricant density", self.density, "kg/m3")
        eta_fixed = check_finite("lubricant eta_fixed", self.eta_fixed, "Pa s")
        if density <= 0.0:
            raise InputError(f"lubricant density must be > 0 kg/m3, got {density!r} kg/m3")
        if eta_fixed < 0.0:
            raise InputError(f"lubricant eta_fixed must be >= 0 Pa s, got {eta_fixed!r} Pa s")
        c1, c2 = walther_fit(self.nu40, self.nu100)
        object.__setattr__(self, "nu40", float(self.nu40))
        object.__setattr__(self, "nu100", float(self.nu100))
        object.__setattr__(self, "density", density)
        object.__setattr__(self, "eta_fixed", eta_fixed)
        object.__setattr__(self, "C1", c1)
        object.__setattr__(self, "C2", c2)

    def viscosity(self, T: float) -> float:
        """Dynamic viscosity at temperature T. [Pa s]

        Parameters
        ----------
        T : float
            Oil temperature, finite and within [200, 800] K. [K]

        Raises
        ------
        InputError
            If T is not finite or outside [200, 800] K (an absurd temperature,
            e.g. °C passed for K).
        """
        temperature = check_finite("oil temperature T", T, "K")
        if not T_MIN <= temperature <= T_MAX:
            raise InputError(f"oil temperature T must be within [{T_MIN}, {T_MAX}] K, "
                             f"got {temperature!r} K")
        if self.eta_fixed > 0.0:
            return self.eta_fixed
        return walther_dynamic(temperature, self.C1, self.C2, self.density)

    def kinematic_viscosity(self, T: float) -> float:
        """Kinematic viscosity at temperature T (eta/rho with a fixed eta). [m²/s]"""
        return self.viscosity(T) / self.density
