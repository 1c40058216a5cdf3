"""Fixed-displacement bidirectional axial piston pump (Takako TFH-040).

Flow, eq. (2.13):             ``Q = D_p w - k_leak dp``
Leakage coefficient, (2.14):  ``k_leak = k_HP / (nu rho)``
Hagen-Poiseuille, (2.15):     ``k_HP = D_p w_nom (1 - eta_vol) nu_nom rho / p_nom``
Torque, eq. (2.16):           ``T = D_p dp / eta_mech``, ``eta_mech = eta_total / eta_vol``

For the design optimisation (quasi-static, numpy arrays, not compiled): eq. (2.13)
solved for the shaft speed, and a Wilson-type torque loss model (Coulomb plus
viscous) in place of eq. (2.16)'s constant mechanical efficiency.

Assumptions: laminar internal leakage from the outlet back to the inlet (no case
drain), proportional to the pressure difference across the pump; constant
mechanical efficiency (the thesis's; it applies the same formula in both power
directions); no pump inertia (it is lumped with the rotor), no flow ripple.
``D_p`` is in m^3/rad (0.40 cc/rev / 2 pi).  The optional
``speed_proportional_flow_loss`` effect removes a fraction ``beta`` of the
displacement flow.
"""

from __future__ import annotations

import math

import numpy as np

from hafo_id._jit import kernel


@kernel
def hagen_poiseuille_coefficient(displacement_m3_rad, nominal_speed_rad_s, volumetric_efficiency,
                                 nominal_viscosity_m2_s, density_kg_m3, nominal_pressure_Pa):
    """Eq. (2.15): ``k_HP = D_p w_nom (1 - eta_vol) nu_nom rho / p_nom`` [m^3]."""
    return (displacement_m3_rad * nominal_speed_rad_s * (1.0 - volumetric_efficiency)
            * nominal_viscosity_m2_s * density_kg_m3 / nominal_pressure_Pa)


@kernel
def leakage_coefficient_m3_s_Pa(k_hp_m3, viscosity_m2_s, density_kg_m3):
    """Eq. (2.14): ``k_leak = k_HP / (nu rho)`` [m^3/(s Pa)]."""
    return k_hp_m3 / (viscosity_m2_s * density_kg_m3)


@kernel
def pump_flow_m3_s(speed_rad_s, pressure_difference_Pa, displacement_m3_rad,
                   leakage_coefficient, speed_loss_fraction):
    """Eq. (2.13), plus the optional speed-proportional loss: ``D_p w (1-beta) - k_leak dp``.

    Returns (Q, dQ/dw, dQ/d dp).
    """
    g = displacement_m3_rad * (1.0 - speed_loss_fraction)
    return g * speed_rad_s - leakage_coefficient * pressure_difference_Pa, g, -leakage_coefficient


@kernel
def pump_torque_Nm(pressure_difference_Pa, displacement_m3_rad, mechanical_efficiency):
    """Eq. (2.16): shaft torque ``D_p dp / eta_mech``."""
    return displacement_m3_rad * pressure_difference_Pa / mechanical_efficiency


@kernel
def pump_torque_characterised_Nm(pressure_difference_Pa, speed_rad_s, displacement_m3_rad, coulomb_Nm,
                                 viscous_Nm_s_rad, pressure_friction_inf, pressure_friction_stribeck,
                                 stribeck_speed_rad_s, speed_scale_rad_s):
    """The pump stage's torque law (``identify/pump.py`` joint model, the
    speed-dependent form of eq. 2.16's ``1/eta_mech``):

    ``T = T_C tanh(w/w_0) + b w + D_p dp (1 + f_inf + f_s exp(-|w|/w_s))``

    Coulomb drag ``T_C`` (``tanh`` regularises its sign at rest, with the motor's
    friction corner ``w_0``), viscous drag ``b`` (at the oil's viscosity), and a
    pressure-proportional friction that rises towards low speed (mixed lubrication
    of the slippers and valve plate; ``w_s`` is held at the lowest speed when the
    stand ran fewer than three speeds).  Returns ``(T, dT/dw, dT/d dp)``."""
    th = math.tanh(speed_rad_s / speed_scale_rad_s)
    ex = math.exp(-abs(speed_rad_s) / stribeck_speed_rad_s)
    f = 1.0 + pressure_friction_inf + pressure_friction_stribeck * ex
    sgn = 1.0 if speed_rad_s > 0.0 else (-1.0 if speed_rad_s < 0.0 else 0.0)
    t = coulomb_Nm * th + viscous_Nm_s_rad * speed_rad_s + displacement_m3_rad * pressure_difference_Pa * f
    dt_dw = (coulomb_Nm * (1.0 - th * th) / speed_scale_rad_s + viscous_Nm_s_rad
             - displacement_m3_rad * pressure_difference_Pa * pressure_friction_stribeck * ex * sgn
             / stribeck_speed_rad_s)
    return t, dt_dw, displacement_m3_rad * f


def pump_speed_for_flow_rad_s(flow_m3_s, pressure_difference_Pa, displacement_m3_rad,
                              leakage_coefficient):
    """Eq. (2.13) solved for the shaft speed: ``w = (Q + k_leak dp) / D_p`` (no
    speed-proportional loss).  Element-wise on numpy arrays."""
    return (np.asarray(flow_m3_s, float) + leakage_coefficient * pressure_difference_Pa) / (
        displacement_m3_rad
    )


def pump_torque_coulomb_viscous_Nm(pressure_difference_Pa, speed_rad_s, displacement_m3_rad,
                                   coulomb_fraction, viscous_coefficient_Pa_s):
    """Shaft torque of a Wilson-type loss model: ``T = D_p (dp + C_f |dp| sgn w + k_visc w)``.

    Pumping, ``eta_mech = 1 / (1 + C_f + k_visc w / dp)``; back-driven (pump as a
    motor) the same terms reduce the torque, so the model never creates energy.
    Element-wise on numpy arrays.
    """
    return displacement_m3_rad * (
        pressure_difference_Pa
        + coulomb_fraction * np.abs(pressure_difference_Pa) * np.sign(speed_rad_s)
        + viscous_coefficient_Pa_s * speed_rad_s
    )
