"""Working fluid: density, viscosity and effective bulk modulus (thesis §2.2.3).

Mineral oil, Table 2.3: bulk modulus ``E_l = 1.8e9 Pa``, density ``870 kg/m^3``,
kinematic viscosity ``40 cSt``.  Density and viscosity are constants (isothermal,
pressure-independent); the effective bulk modulus follows eq. (2.22).
"""

from __future__ import annotations

from hafo_id._jit import kernel
from hafo_id.components.smoothing import soft_ramp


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
