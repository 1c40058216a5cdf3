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

The other architecture, where the thesis is silent (its "P 0.09, I 0.75" state no
units): the servo amplifiers such motors are sold with cascade the speed PI on a
current loop.  The PI (gains in A s/rad and A/rad) commands a current
``i_ref = clamp(K_P e + z)``, clamped at the limit ``i_max`` (effect
``motor_torque_limit``; none without it) and at what the supply can push at the speed,
``(V_s - K_b w) / R``; the current follows the command with the winding's time constant
``L / R`` (the inner loop is at least that fast), and the integrator has
back-calculation anti-windup, ``dz/dt = K_I e + K_aw (i_ref - i_PI)``
(:func:`cascade_current_reference_A`).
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
def cascade_current_reference_A(speed_error_rad_s, integrator_A, kp_A_s_rad, speed_rad_s, supply_voltage_V,
                                back_emf_constant_V_s_rad, resistance_ohm, current_limit_on, current_limit_A,
                                smoothing_A):
    """The current a cascaded drive's speed PI commands (module docstring).

    ``i_PI = K_P e + z``, clamped with C1 corners of width ``smoothing_A`` at
    ``[-i_max, min(i_max, (V_s - K_b w) / R)]`` (``i_max`` infinite with the limit off).
    Returns ``(i_ref, i_PI, d i_ref / d i_PI, d i_ref / d w)`` (the last at fixed
    command and integrator, through ``e`` and the supply's clamp).
    """
    i_pi = kp_A_s_rad * speed_error_rad_s + integrator_A
    i_v = (supply_voltage_V - back_emf_constant_V_s_rad * speed_rad_s) / resistance_ohm
    di_v_dw = -back_emf_constant_V_s_rad / resistance_ohm
    if current_limit_on > 0.5:
        lim = current_limit_A
        g, dg = soft_ramp(lim - i_v, smoothing_A)
        upper = lim - g
        dupper_dw = dg * di_v_dw
    else:  # the limit-on form at an infinite limit, without its rounding (lim - (lim - i_v))
        lim = 1e9
        upper = i_v + 0.5 * smoothing_A
        dupper_dw = di_v_dw
    a, da = soft_ramp(i_pi - (upper - 0.5 * smoothing_A), smoothing_A)
    b, db = soft_ramp((-lim + 0.5 * smoothing_A) - i_pi, smoothing_A)
    dr_dpi = 1.0 - da - db
    return i_pi - a + b, i_pi, dr_dpi, -dr_dpi * kp_A_s_rad + da * dupper_dw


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
