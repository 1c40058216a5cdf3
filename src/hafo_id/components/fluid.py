"""Working fluid: density, viscosity and effective bulk modulus (thesis §2.2.3).

Mineral oil, Table 2.3: bulk modulus ``E_l = 1.8e9 Pa``, density ``870 kg/m^3``,
kinematic viscosity ``40 cSt``.  Within a run density and viscosity are constants
(isothermal, pressure-independent); the effective bulk modulus follows eq. (2.22).
From run to run the viscosity follows the oil's temperature
(:func:`viscosity_at_temperature_m2_s`).
"""

from __future__ import annotations

import math

import numpy as np

from hafo_id._jit import kernel
from hafo_id.components.smoothing import soft_ramp


def viscosity_at_temperature_m2_s(temperature_degC, viscosity_ref_m2_s: float,
                                  reference_temperature_degC: float = 40.0,
                                  coefficient_per_K: float = 0.03):
    """Kinematic viscosity of the oil at a temperature: the exponential (Reynolds) law
    of the raw-data contract (``fluid.viscosity_temperature_coeff_per_K``),

    ``nu(T) = nu_ref exp(-c (T - T_ref))``.

    Parameters
    ----------
    temperature_degC : float or array
        Oil temperature [degC].
    viscosity_ref_m2_s : float
        ``nu_ref``, the viscosity at ``reference_temperature_degC`` [m2/s] (the
        dataset's ``fluid.viscosity_*``; Table 2.3: 40 cSt).
    reference_temperature_degC : float
        ``T_ref`` [degC] (``fluid.reference_temperature_degC``; default 40 degC, the
        ISO VG grading temperature).
    coefficient_per_K : float
        ``c`` [1/K] (``fluid.viscosity_temperature_coeff_per_K``; default 0.03, the
        contract's documented default).  For comparison, the Walther/ASTM D341 curve
        of an ISO VG 32-46 mineral hydraulic oil of viscosity index about 100 (through
        its 40 and 100 degC viscosities) has ``-d ln(nu)/dT`` = 0.043-0.046 1/K at
        40 degC (0.033-0.062 1/K between 20 and 60 degC): a dataset should state its
        oil's value.

    Returns
    -------
    float or ndarray
        ``nu(T)`` [m2/s]: ``nu_ref`` at ``T_ref``, falling by a factor ``e`` every
        ``1/c`` kelvin; constant when ``c = 0``.

    Notes
    -----
    The exponential law is the Walther equation ``log10 log10(nu_cSt + 0.7) = A -
    B log10(T_K)`` linearised about ``T_ref`` (with ``c`` its local slope): for the
    VG 32 oil above it is within about 3 % of Walther for ``|T - T_ref| <= 10 K`` and
    underestimates the change by 10-13 % at 20 K, so it suits a lift test's oil
    (ambient to about 50 degC) better than cold starts.
    """
    if not (math.isfinite(viscosity_ref_m2_s) and viscosity_ref_m2_s > 0):
        raise ValueError(f"viscosity_ref_m2_s must be finite and > 0, got {viscosity_ref_m2_s!r}")
    if not (math.isfinite(coefficient_per_K) and coefficient_per_K >= 0):
        raise ValueError(f"coefficient_per_K must be finite and >= 0, got {coefficient_per_K!r}")
    if not math.isfinite(reference_temperature_degC):
        raise ValueError(f"reference_temperature_degC must be finite, got {reference_temperature_degC!r}")
    t = np.asarray(temperature_degC, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("temperature_degC must be finite (a missing temperature is no temperature)")
    if np.any(t <= -273.15):
        raise ValueError("temperature_degC must be above absolute zero")
    nu = viscosity_ref_m2_s * np.exp(-coefficient_per_K * (t - reference_temperature_degC))
    return float(nu) if nu.ndim == 0 else nu


@kernel
def dynamic_viscosity_Pa_s(kinematic_viscosity_m2_s, density_kg_m3):
    """mu = nu * rho."""
    return kinematic_viscosity_m2_s * density_kg_m3


@kernel
def effective_bulk_modulus(pressure_gauge_Pa, bulk_modulus_liquid_Pa, gas_fraction,
                           polytropic_index, atmospheric_pressure_Pa):
    """Effective bulk modulus of oil with entrained gas, eq. (2.22) [41].

    ``E = E_l (1 + a (pa/(pa+p))^(1/n)) / (1 + a pa^(1/n) E_l / (n (pa+p)^((n+1)/n)))``

    with ``a`` the relative gas content (gas volume / liquid volume at atmospheric
    pressure), ``n`` the polytropic index of the gas, ``p`` the gauge pressure.
    Assumptions: gas dispersed and in thermal equilibrium following ``p V^n = const``,
    no gas dissolution.  With ``a = 0`` it returns ``E_l`` exactly (the thesis's
    prototype runs).  The absolute pressure is floored smoothly at 1 % of
    atmospheric so that the law stays finite under cavitating suction.

    Returns (E [Pa], dE/dp [-]).
    """
    if gas_fraction == 0.0:
        return bulk_modulus_liquid_Pa, 0.0
    floor = 0.01 * atmospheric_pressure_Pa
    r, dr = soft_ramp(atmospheric_pressure_Pa + pressure_gauge_Pa - floor, 0.01 * atmospheric_pressure_Pa)
    p_abs = floor + r
    inv_n = 1.0 / polytropic_index
    num = 1.0 + gas_fraction * (atmospheric_pressure_Pa / p_abs) ** inv_n
    dnum = -gas_fraction * inv_n * atmospheric_pressure_Pa**inv_n * p_abs ** (-inv_n - 1.0)
    c = gas_fraction * atmospheric_pressure_Pa**inv_n * bulk_modulus_liquid_Pa * inv_n
    den = 1.0 + c * p_abs ** (-(1.0 + inv_n))
    dden = -c * (1.0 + inv_n) * p_abs ** (-(2.0 + inv_n))
    e = bulk_modulus_liquid_Pa * num / den
    de = bulk_modulus_liquid_Pa * (dnum * den - num * dden) / (den * den) * dr
    return e, de
