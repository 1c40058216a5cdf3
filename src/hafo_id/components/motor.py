"""Brushless DC motor (maxon EC 45 flat 370426) with its speed controller.

Electrical side, eq. (2.11):  ``V_in = K_b w + i R + L di/dt``
Mechanical side, eq. (2.12):  ``J dw/dt = K_t i - T_friction - T_load``

Assumptions (thesis §2.2.2): the brushless motor with its integrated electronics is
an equivalent DC motor (commutation, PWM ripple and iron losses are not modelled);
``K_b`` comes from the datasheet speed constant (268 rpm/V), ``K_t`` from the
torque constant (35.7 mNm/A) - their small mismatch (0.2 %) is kept as the thesis
keeps two constants and appears as a conversion term in the energy balance.
``T_friction`` is the bearing/brush-free drag from the datasheet no-load current,
Coulomb-like, regularised with ``tanh``.

Speed controller (§2.2.2, §2.4.1): a PI loop on shaft speed acting on motor voltage,
``u = K_P (w_cmd - w) + z``, ``dz/dt = K_I (w_cmd - w) + K_aw (V - u)`` with the
thesis's ``K_P = 0.09`` and ``K_I = 0.75`` (interpreted in SI: V per rad/s and V per
rad - the thesis does not state the units).  The output is saturated at the supply
voltage, ``V = sat(u, -V_s, V_s)``, with C1 corners, and back-calculation anti-windup
(gain ``K_aw``) keeps the integrator bounded while saturated; inside the limits
``V = u`` exactly and the loop is the thesis's PI.  The drive's current limit is an
optional effect (``motor_torque_limit``): a proportional current limiter subtracts
``K_lim * ramp(|i| - i_max)`` from ``u`` before the saturation.
"""

from __future__ import annotations

import math

from hafo_id._jit import kernel
from hafo_id.components.smoothing import soft_ramp, soft_saturation


@kernel
def pi_controller_output_V(speed_error_rad_s, integrator_V, kp_V_s_rad):
    """Unsaturated PI output ``u = K_P e + z`` (z is the integral term in volts)."""
    return kp_V_s_rad * speed_error_rad_s + integrator_V


@kernel
def drive_voltage_V(u_V, current_A, supply_voltage_V, smoothing_V,
                    current_limit_on, current_limit_A, current_limit_gain_V_A,
                    current_limit_smoothing_A):
    """Voltage the drive applies: current limiter (optional) then supply saturation.

    Returns (V, dV/du, dV/di).
    """
    v_pre = u_V
    dpre_di = 0.0
    if current_limit_on != 0.0:
        a, da = soft_ramp(current_A - current_limit_A, current_limit_smoothing_A)
        b, db = soft_ramp(-current_A - current_limit_A, current_limit_smoothing_A)
        v_pre = u_V - current_limit_gain_V_A * (a - b)
        dpre_di = -current_limit_gain_V_A * (da + db)
    v, dv = soft_saturation(v_pre, -supply_voltage_V, supply_voltage_V, smoothing_V)
    return v, dv, dv * dpre_di


@kernel
def integrator_rate_V_s(speed_error_rad_s, u_V, v_V, ki_V_rad, antiwindup_gain_1_s):
    """PI integrator with back-calculation anti-windup: ``K_I e + K_aw (V - u)``."""
    return ki_V_rad * speed_error_rad_s + antiwindup_gain_1_s * (v_V - u_V)


@kernel
def current_rate_A_s(voltage_V, speed_rad_s, current_A, resistance_ohm, inductance_H,
                     back_emf_constant_V_s_rad):
    """Eq. (2.11) solved for di/dt: ``(V - K_b w - R i) / L``."""
    return (voltage_V - back_emf_constant_V_s_rad * speed_rad_s - resistance_ohm * current_A) / inductance_H


@kernel
def friction_torque_Nm(speed_rad_s, friction_torque_Nm_, speed_scale_rad_s):
    """Motor drag ``T_f tanh(w / w_s)``.  Returns (T, dT/dw)."""
    th = math.tanh(speed_rad_s / speed_scale_rad_s)
    return friction_torque_Nm_ * th, friction_torque_Nm_ * (1.0 - th * th) / speed_scale_rad_s


@kernel
def speed_rate_rad_s2(current_A, friction_Nm, load_torque_Nm, torque_constant_Nm_A, inertia_kg_m2):
    """Eq. (2.12) solved for dw/dt: ``(K_t i - T_friction - T_load) / J``."""
    return (torque_constant_Nm_A * current_A - friction_Nm - load_torque_Nm) / inertia_kg_m2
