"""The assembled lift-test circuit of Fig. 2.5: right-hand side and analytic Jacobian.

States (see :mod:`hafo_id.circuit.layout`): motor current, motor speed, PI integral
term, rod and cap pressures, piston position and velocity.

Circuit (retraction, the lift test): supply -> drive (PI speed loop, saturation) ->
motor -> pump; pump outlet -> pipe -> rod chamber; pump inlet <- cap chamber (the
cap line is the suction line).  The cap chamber relieves its excess oil
(``(A_C - A_R) v``) through the cap-side check valve (125 psi) to the tank; the 1 psi
make-up valve lets the suction draw oil from the tank if it falls below tank
pressure.  A leakage orifice (2.21) connects the rod and cap chambers.

The pump-pipe pair is algebraic (no volume between them): the pump flow ``Q`` solves
``Q = D_p w (1 - beta) - k_leak (p_R + dp_pipe(Q) - p_C)`` by Newton's method (the
map is monotone; two iterations reach machine precision), and its derivatives
follow from the implicit-function theorem.

The right-hand side is built by a factory (:func:`make_circuit`) for the registered
term effects (:mod:`hafo_id.effects.registry`): at each hook of
:data:`~hafo_id.effects.registry.HOOKS` (the piston's force balance, the rod-to-cap
leak flow, the leak orifice's area) the effects' kernels are chained -- each link a
closure over the previous link, one kernel and the indices of its slot block and its
"on" slot, compiled by :func:`hafo_id._jit.closure_kernel` so that the machine code
is cached on disk across processes, keyed on the source of every kernel in the chain
(:func:`hafo_id._jit.stable_key`).  An effect whose "on" slot is 0 is skipped.

The circuit's ``evaluate`` is the one source of truth: it returns the state
derivative, fills the Jacobian on request and the derived signals (flows, forces,
powers) on request.  ``lift_rhs`` and ``lift_jacobian`` are its two faces in the
integrator's protocol (:func:`hafo_id.solvers.make_rodas4`).  :func:`circuit`
returns the circuit of the registry's current effects (built once per set of term
effects); the module-level :func:`evaluate` calls it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import prange

from hafo_id._jit import closure_kernel, inline_kernel, kernel
from hafo_id.circuit.layout import (
    A_ACCELERATION_M_S2,
    A_BULK_MODULUS_CAP_PA,
    A_BULK_MODULUS_ROD_PA,
    A_CONTROLLER_OUTPUT_V,
    A_DRIVE_CURRENT_A,
    A_END_STOP_FORCE_N,
    A_FLOW_CHECK_CAP_M3_S,
    A_FLOW_CHECK_ROD_M3_S,
    A_FLOW_COMPRESSION_CAP_M3_S,
    A_FLOW_COMPRESSION_ROD_M3_S,
    A_FLOW_LEAK_M3_S,
    A_FRICTION_FORCE_N,
    A_HYDRAULIC_FORCE_N,
    A_MOTOR_FRICTION_TORQUE_NM,
    A_MOTOR_SPEED_COMMAND_RAD_S,
    A_MOTOR_TORQUE_NM,
    A_MOTOR_VOLTAGE_V,
    A_PIPE_PRESSURE_DROP_PA,
    A_POWER_CHECK_VALVE_LOSS_W,
    A_POWER_COMPRESSION_W,
    A_POWER_CYLINDER_INPUT_W,
    A_POWER_DAMPING_W,
    A_POWER_ELECTRICAL_W,
    A_POWER_END_STOP_W,
    A_POWER_FRICTION_W,
    A_POWER_LEAK_LOSS_W,
    A_POWER_LOAD_W,
    A_POWER_MOTOR_CONVERSION_W,
    A_POWER_MOTOR_COPPER_W,
    A_POWER_MOTOR_FRICTION_W,
    A_POWER_MOTOR_INDUCTANCE_W,
    A_POWER_MOTOR_KINETIC_W,
    A_POWER_PIPE_LOSS_W,
    A_POWER_PISTON_KINETIC_W,
    A_POWER_PUMP_HYDRAULIC_W,
    A_POWER_PUMP_LOSS_W,
    A_POWER_PUMP_SHAFT_W,
    A_POWER_TANK_W,
    A_PUMP_FLOW_M3_S,
    A_PUMP_OUTLET_PRESSURE_PA,
    A_PUMP_PRESSURE_DIFFERENCE_PA,
    A_PUMP_TORQUE_NM,
    A_SUPPLY_CURRENT_A,
    A_VOLUME_CAP_M3,
    A_VOLUME_ROD_M3,
    CAP_CHECK_VALVE,
    CAP_TANK,
    P_ATMOSPHERIC_PRESSURE_PA,
    P_CAP_MODE,
    P_CHECK_VALVE_CAP_AREA_LEAK_M2,
    P_CHECK_VALVE_CAP_AREA_MAX_M2,
    P_CHECK_VALVE_CAP_CRACKING_PA,
    P_CHECK_VALVE_CAP_RANGE_PA,
    P_CHECK_VALVE_ROD_AREA_LEAK_M2,
    P_CHECK_VALVE_ROD_AREA_MAX_M2,
    P_CHECK_VALVE_ROD_CRACKING_PA,
    P_CHECK_VALVE_ROD_RANGE_PA,
    P_COMMAND_RAMP_RATE_RAD_S2,
    P_COMMAND_START_S,
    P_CONTROLLER_ANTIWINDUP_GAIN_1_S,
    P_CONTROLLER_KI_A_RAD,
    P_CONTROLLER_KI_V_RAD,
    P_CONTROLLER_KP_A_S_RAD,
    P_CONTROLLER_KP_V_S_RAD,
    P_CONTROLLER_SATURATION_SMOOTHING_V,
    P_CURRENT_LIMIT_A,
    P_CURRENT_LIMIT_GAIN_V_A,
    P_CURRENT_LIMIT_ON,
    P_CURRENT_LIMIT_SMOOTHING_A,
    P_CYLINDER_AREA_CAP_M2,
    P_CYLINDER_AREA_ROD_M2,
    P_CYLINDER_DAMPING_N_S_M,
    P_CYLINDER_DEAD_VOLUME_CAP_M3,
    P_CYLINDER_DEAD_VOLUME_ROD_M3,
    P_CYLINDER_LEAK_AREA_M2,
    P_CYLINDER_LEAK_DISCHARGE_COEFFICIENT,
    P_CYLINDER_STROKE_M,
    P_DRIVE_CURRENT_MODE,
    P_END_STOP_DAMPING_N_S_M,
    P_END_STOP_SMOOTHING_M,
    P_END_STOP_STIFFNESS_N_M,
    P_FLUID_BULK_MODULUS_PA,
    P_FLUID_DENSITY_KG_M3,
    P_FLUID_VISCOSITY_M2_S,
    P_GAS_FRACTION,
    P_LOAD_N,
    P_MOTOR_BACK_EMF_CONSTANT_V_S_RAD,
    P_MOTOR_FRICTION_SPEED_SCALE_RAD_S,
    P_MOTOR_FRICTION_TORQUE_NM,
    P_MOTOR_FRICTION_VISCOUS_NM_S_RAD,
    P_MOTOR_INDUCTANCE_H,
    P_MOTOR_INERTIA_KG_M2,
    P_MOTOR_RESISTANCE_OHM,
    P_MOTOR_TORQUE_CONSTANT_NM_A,
    P_MOVING_MASS_KG,
    P_ORIFICE_TRANSITION_PRESSURE_PA,
    P_PIPE_DIAMETER_M,
    P_PIPE_LENGTH_M,
    P_PIPE_REYNOLDS_LAMINAR,
    P_PIPE_REYNOLDS_TURBULENT,
    P_POLYTROPIC_INDEX,
    P_PUMP_DISPLACEMENT_M3_RAD,
    P_PUMP_FRICTION_STRIBECK_SPEED_RAD_S,
    P_PUMP_LEAKAGE_COEFFICIENT_M3_S_PA,
    P_PUMP_MECHANICAL_EFFICIENCY,
    P_PUMP_PRESSURE_FRICTION_STRIBECK,
    P_PUMP_SPEED_LOSS_FRACTION,
    P_PUMP_TORQUE_COULOMB_NM,
    P_PUMP_TORQUE_VISCOUS_NM_S_RAD,
    P_SPEED_COMMAND_RAD_S,
    P_SPEED_INPUT_ON,
    P_SPEED_INPUT_TABLE_INDEX,
    P_SUPPLY_VOLTAGE_V,
    P_TANK_CONNECTION_AREA_M2,
    P_TANK_PRESSURE_PA,
    P_VALVE_DISCHARGE_COEFFICIENT,
    P_VALVE_SMOOTHING,
    ModelLayout,
)
from hafo_id.circuit.recorded_input import table_input
from hafo_id.components.cylinder import (
    chamber_volumes_m3,
    end_stop_force_N,
    hydraulic_force_N,
    piston_acceleration_m_s2,
    pressure_rate_Pa_s,
)
from hafo_id.components.fluid import effective_bulk_modulus
from hafo_id.components.motor import (
    cascade_current_reference_A,
    current_rate_A_s,
    drive_voltage_V,
    friction_torque_Nm,
    integrator_rate_V_s,
    pi_controller_output_V,
    speed_rate_rad_s2,
)
from hafo_id.components.pipe import pipe_pressure_drop_Pa
from hafo_id.components.pump import pump_flow_m3_s, pump_torque_characterised_Nm
from hafo_id.components.supply import electrical_power_W, supply_current_A
from hafo_id.components.valves import check_valve_flow_m3_s, orifice_flow_m3_s


@kernel
def speed_command(t, t_region, p):
    """Commanded speed and its time derivative.  ``t_region`` picks the branch of the
    piecewise command (the integrator passes a time inside the current segment, so a
    stage evaluated exactly on a corner stays on the segment's side)."""
    t0 = p[P_COMMAND_START_S]
    if t_region < t0:
        return 0.0, 0.0
    w = p[P_SPEED_COMMAND_RAD_S]
    rate = p[P_COMMAND_RAMP_RATE_RAD_S2]
    if rate <= 0.0:
        return w, 0.0
    if t_region >= t0 + abs(w) / rate:
        return w, 0.0
    return math.copysign(rate * (t - t0), w), math.copysign(rate, w)


@inline_kernel
def solve_pump_pipe(speed, p_rod, p_cap, p):
    """Pump flow through the pipe (algebraic loop).  Returns
    (Q, dQ/dw, dQ/dp_R, dQ/dp_C, dp_pipe, d dp_pipe/dQ)."""
    dpp = p[P_PUMP_DISPLACEMENT_M3_RAD]
    kl = p[P_PUMP_LEAKAGE_COEFFICIENT_M3_S_PA]
    beta = p[P_PUMP_SPEED_LOSS_FRACTION]
    d = p[P_PIPE_DIAMETER_M]
    ln = p[P_PIPE_LENGTH_M]
    rho = p[P_FLUID_DENSITY_KG_M3]
    nu = p[P_FLUID_VISCOSITY_M2_S]
    rel = p[P_PIPE_REYNOLDS_LAMINAR]
    ret = p[P_PIPE_REYNOLDS_TURBULENT]
    q0, dq_dw, dq_ddp = pump_flow_m3_s(speed, p_rod - p_cap, dpp, kl, beta)
    # laminar pipe: the loop is linear, solve it in closed form
    drop, ddrop = pipe_pressure_drop_Pa(q0, d, ln, rho, nu, rel, ret)
    q = q0 / (1.0 + kl * ddrop)
    area = 0.25 * math.pi * d * d
    if abs(q) / area * d / nu <= rel and abs(q0) / area * d / nu <= rel:
        gp = 1.0 + kl * ddrop
        return q, dq_dw / gp, dq_ddp / gp, -dq_ddp / gp, ddrop * q, ddrop
    q = q0
    drop = 0.0
    ddrop = 0.0
    for _ in range(20):
        drop, ddrop = pipe_pressure_drop_Pa(q, d, ln, rho, nu, rel, ret)
        g = q - q0 + kl * drop
        gp = 1.0 + kl * ddrop
        step = g / gp
        q -= step
        if abs(step) <= 1e-15 * (abs(q) + 1e-12):
            break
    drop, ddrop = pipe_pressure_drop_Pa(q, d, ln, rho, nu, rel, ret)
    gp = 1.0 + kl * ddrop
    return q, dq_dw / gp, dq_ddp / gp, -dq_ddp / gp, drop, ddrop


@inline_kernel
def _no_force(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p):
    """Hook ``piston_force`` with no term: no force."""
    return 0.0, 0.0, 0.0, 0.0, 0.0


@inline_kernel
def _no_flow(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p):
    """Hook ``rod_cap_leak_flow`` with no term: no flow besides the orifice."""
    return 0.0, 0.0, 0.0, 0.0, 0.0


@inline_kernel
def _same_area(area_m2, darea_dpr, darea_dpc, pressure_rod_Pa, pressure_cap_Pa, p):
    """Hook ``rod_cap_leak_area`` with no term: the orifice area as it is."""
    return area_m2, darea_dpr, darea_dpc


def _sum_link(prev, term, b: int, on: int):
    """``prev`` plus ``term`` (an additive hook: piston_force, rod_cap_leak_flow) when
    the term's "on" slot ``p[on]`` is not 0; ``b`` is the first slot of its block.

    The switch sits in a function of its own and the link adds without a branch: a
    branch around a call that takes the parameter vector would keep numba from pruning
    the vector's reference counting (two atomic operations per link and evaluation,
    ~15 ns); written this way an effect that is off costs a compare."""

    def gated(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p):
        if p[on] != 0.0:
            return term(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p, b)
        return 0.0, 0.0, 0.0, 0.0, 0.0

    gated = closure_kernel(gated, inline=True)

    def link(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p):
        f, f_pr, f_pc, f_x, f_v = prev(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p)
        g, g_pr, g_pc, g_x, g_v = gated(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p)
        return f + g, f_pr + g_pr, f_pc + g_pc, f_x + g_x, f_v + g_v

    return closure_kernel(link, inline=True)


def _map_link(prev, term, b: int, on: int):
    """``term`` applied to the result of ``prev`` (a transforming hook:
    rod_cap_leak_area) when the term's "on" slot ``p[on]`` is not 0 (switch in a
    function of its own, as in :func:`_sum_link`)."""

    def gated(area_m2, darea_dpr, darea_dpc, pressure_rod_Pa, pressure_cap_Pa, p):
        if p[on] != 0.0:
            return term(area_m2, darea_dpr, darea_dpc, pressure_rod_Pa, pressure_cap_Pa, p, b)
        return area_m2, darea_dpr, darea_dpc

    gated = closure_kernel(gated, inline=True)

    def link(area_m2, darea_dpr, darea_dpc, pressure_rod_Pa, pressure_cap_Pa, p):
        a, a_pr, a_pc = prev(area_m2, darea_dpr, darea_dpc, pressure_rod_Pa, pressure_cap_Pa, p)
        return gated(a, a_pr, a_pc, pressure_rod_Pa, pressure_cap_Pa, p)

    return closure_kernel(link, inline=True)


#: each hook: the function with no term and how a term joins the chain
_HOOK_CHAINS = {"piston_force": (_no_force, _sum_link), "rod_cap_leak_flow": (_no_flow, _sum_link),
                "rod_cap_leak_area": (_same_area, _map_link)}


def hook_chains(layout: ModelLayout) -> dict:
    """hook name -> the compiled chain of the layout's term effects at that hook."""
    chains = {hook: empty for hook, (empty, _) in _HOOK_CHAINS.items()}
    for eff in layout.effects:
        if eff.hook not in _HOOK_CHAINS:
            raise ValueError(f"effect {eff.name}: the circuit has no hook {eff.hook!r}; hooks: {sorted(_HOOK_CHAINS)}")
        chains[eff.hook] = _HOOK_CHAINS[eff.hook][1](chains[eff.hook], eff.kernel, layout.first[eff.name],
                                                      layout.on[eff.name])
    return chains


@dataclass(frozen=True)
class Circuit:
    """The compiled circuit of one set of term effects (built by :func:`make_circuit`).

    Attributes
    ----------
    layout : ModelLayout
        Its parameter vector's layout.
    evaluate : numba dispatcher
        ``evaluate(t, t_region, y, p, dy, jac, aux) -> (df_i/dt, df_w/dt, df_z/dt)``: ``dy = f(t, y; p)``,
        ``jac = df/dy`` unless ``jac`` is None, derived signals into ``aux`` unless
        ``aux`` is None; returns the non-zero components of ``df/dt``: current and
        integrator through the command, or the speed through the recorded speed input.
    lift_rhs, lift_jacobian : numba dispatchers
        ``evaluate`` in the integrator's protocol (``fun``, ``jac`` of
        :func:`hafo_id.solvers.make_rodas4`).
    signal_table : numba dispatcher
        ``signal_table(t_eval, states, p, breaks, table, out_dy)``: derived signals
        and state derivatives at the samples, in one pass into the rows of ``table`` (n x (1 + 7 + derived)): time, states, derived
        signals (:attr:`hafo_id.circuit.result.SimulationResult.frame`'s block); the
        state derivatives into ``out_dy`` unless it has no rows.
    signal_batch : numba dispatcher
        ``signal_batch(T, OUT, n_eval, P, B, n_breaks, TABLE)``: ``signal_table`` for
        every member of a batch of simulations, in parallel threads (``prange``).
    """

    layout: ModelLayout
    evaluate: object
    lift_rhs: object
    lift_jacobian: object
    signal_table: object
    signal_batch: object


def make_circuit(layout: ModelLayout) -> Circuit:
    """Build the circuit's compiled functions for ``layout``'s term effects.

    Parameters
    ----------
    layout : ModelLayout
        The base slots and the term effects' blocks
        (:func:`hafo_id.circuit.layout.model_layout`).

    Returns
    -------
    Circuit
        Compiled lazily on first call, or loaded from the on-disk cache.
    """
    hooks = hook_chains(layout)
    piston_force = hooks["piston_force"]
    leak_flow = hooks["rod_cap_leak_flow"]
    leak_area = hooks["rod_cap_leak_area"]

    def evaluate(t, t_region, y, p, dy, jac, aux):
        """Right-hand side ``dy = f(t, y; p)``; ``jac`` = df/dy unless ``jac`` is None;
        derived signals into ``aux`` unless ``aux`` is None (numba compiles a version per
        combination and prunes the unused branches).  Returns the non-zero components of
        df/dt (current and integrator through the command; the speed through the
        recorded speed input)."""
        i = y[0]
        w = y[1]
        z = y[2]
        pr = y[3]
        pc = y[4]
        x = y[5]
        v = y[6]

        # ---- drive: PI speed loop, current limit, supply saturation (motor.py)
        wc, wc_rate = speed_command(t, t_region, p)
        kp = p[P_CONTROLLER_KP_V_S_RAD]
        ki = p[P_CONTROLLER_KI_V_RAD]
        kaw = p[P_CONTROLLER_ANTIWINDUP_GAIN_1_S]
        vs = p[P_SUPPLY_VOLTAGE_V]
        e = wc - w
        u = pi_controller_output_V(e, z, kp)
        volt, dv_du, dv_di = drive_voltage_V(u, i, vs, p[P_CONTROLLER_SATURATION_SMOOTHING_V],
                                             p[P_CURRENT_LIMIT_ON], p[P_CURRENT_LIMIT_A],
                                             p[P_CURRENT_LIMIT_GAIN_V_A], p[P_CURRENT_LIMIT_SMOOTHING_A])
        res = p[P_MOTOR_RESISTANCE_OHM]
        ind = p[P_MOTOR_INDUCTANCE_H]
        kb = p[P_MOTOR_BACK_EMF_CONSTANT_V_S_RAD]
        kt = p[P_MOTOR_TORQUE_CONSTANT_NM_A]
        jm = p[P_MOTOR_INERTIA_KG_M2]
        dy[0] = current_rate_A_s(volt, w, i, res, ind, kb)
        dy[2] = integrator_rate_V_s(e, u, volt, ki, kaw)
        # the cascaded drive (drive_current_mode 1; motor.py): the PI commands a clamped
        # current that the inner loop tracks with the winding's L/R; the terminal voltage
        # is what eq. (2.11) needs for that current
        cascade = p[P_DRIVE_CURRENT_MODE] > 0.5
        tau_c = ind / res
        dr_dpi = 0.0
        dr_dw = 0.0
        kp_a = p[P_CONTROLLER_KP_A_S_RAD]
        ki_a = p[P_CONTROLLER_KI_A_RAD]
        if cascade:
            i_ref, i_pi, dr_dpi, dr_dw = cascade_current_reference_A(
                e, z, kp_a, w, vs, kb, res, p[P_CURRENT_LIMIT_ON], p[P_CURRENT_LIMIT_A], p[P_CURRENT_LIMIT_SMOOTHING_A])
            dy[0] = (i_ref - i) / tau_c
            dy[2] = ki_a * e + kaw * (i_ref - i_pi)
            volt = res * i + kb * w + ind * dy[0]
            u = volt  # the controller's output is the voltage it applies
        # the recorded speed as the input (LiftExperiment.speed_input): the pump turns at
        # the tabulated speed; the drive's states are held and not integrated
        speed_in = p[P_SPEED_INPUT_ON] != 0.0
        ws_rate = 0.0
        ws_curv = 0.0
        if speed_in:
            _ws, ws_rate, ws_curv = table_input(t, p, int(p[P_SPEED_INPUT_TABLE_INDEX]))
            dy[0] = 0.0
            dy[2] = 0.0

        # ---- pump and pipe (pump.py, pipe.py)
        q, dq_dw, dq_dpr, dq_dpc, drop, ddrop = solve_pump_pipe(w, pr, pc, p)
        dpp = p[P_PUMP_DISPLACEMENT_M3_RAD]
        eta = p[P_PUMP_MECHANICAL_EFFICIENCY]
        dp_pump = pr - pc + drop
        # the pump's torque: eq. (2.16) D_p dp / eta_mech, plus the pump stage's drag and
        # low-speed pressure friction where it characterised them (0 in the thesis's set)
        w0 = p[P_MOTOR_FRICTION_SPEED_SCALE_RAD_S]
        tp, dtp_dw, dtp_ddp = pump_torque_characterised_Nm(
            dp_pump, w, dpp, p[P_PUMP_TORQUE_COULOMB_NM], p[P_PUMP_TORQUE_VISCOUS_NM_S_RAD], 1.0 / eta - 1.0,
            p[P_PUMP_PRESSURE_FRICTION_STRIBECK], p[P_PUMP_FRICTION_STRIBECK_SPEED_RAD_S], w0)
        # the motor's drag: eq. (2.12)'s Coulomb term plus the motor stage's viscous drag
        tf, dtf = friction_torque_Nm(w, p[P_MOTOR_FRICTION_TORQUE_NM], w0)
        tf += p[P_MOTOR_FRICTION_VISCOUS_NM_S_RAD] * w
        dtf += p[P_MOTOR_FRICTION_VISCOUS_NM_S_RAD]
        dy[1] = speed_rate_rad_s2(i, tf, tp, kt, jm)
        i_drive = i
        if speed_in:
            dy[1] = ws_rate
            # the current the shaft needs (eq. 2.12 solved for i) and the terminal voltage
            # that drives it (eq. 2.11, L di/dt neglected beside R i at the record's rate)
            i_drive = (jm * ws_rate + tf + tp) / kt
            volt = res * i_drive + kb * w

        # ---- cylinder leakage (cylinder.py eq. 2.21; hooks rod_cap_leak_area, rod_cap_leak_flow)
        rho = p[P_FLUID_DENSITY_KG_M3]
        ptr = p[P_ORIFICE_TRANSITION_PRESSURE_PA]
        a0, da_dpr, da_dpc = leak_area(p[P_CYLINDER_LEAK_AREA_M2], 0.0, 0.0, pr, pc, p)
        ql, dql_dd, dql_da = orifice_flow_m3_s(pr - pc, a0, p[P_CYLINDER_LEAK_DISCHARGE_COEFFICIENT], rho, ptr)
        dql_dpr = dql_dd + dql_da * da_dpr
        dql_dpc = -dql_dd + dql_da * da_dpc
        tq, tq_dpr, tq_dpc, dql_dx, dql_dv = leak_flow(pr, pc, x, v, p)
        ql += tq
        dql_dpr += tq_dpr
        dql_dpc += tq_dpc

        # ---- cap-side relief (valves.py)
        pt = p[P_TANK_PRESSURE_PA]
        mode = p[P_CAP_MODE]
        cd = p[P_VALVE_DISCHARGE_COEFFICIENT]
        sm = p[P_VALVE_SMOOTHING]
        qcv = 0.0
        dqcv = 0.0
        qmk = 0.0
        dqmk = 0.0
        if mode == CAP_CHECK_VALVE:
            qcv, dqcv = check_valve_flow_m3_s(pc - pt, p[P_CHECK_VALVE_CAP_CRACKING_PA], p[P_CHECK_VALVE_CAP_RANGE_PA],
                                              p[P_CHECK_VALVE_CAP_AREA_MAX_M2], p[P_CHECK_VALVE_CAP_AREA_LEAK_M2],
                                              cd, rho, ptr, sm)
            qmk, dqmk_d = check_valve_flow_m3_s(pt - pc, p[P_CHECK_VALVE_ROD_CRACKING_PA], p[P_CHECK_VALVE_ROD_RANGE_PA],
                                                p[P_CHECK_VALVE_ROD_AREA_MAX_M2], p[P_CHECK_VALVE_ROD_AREA_LEAK_M2],
                                                cd, rho, ptr, sm)
            dqmk = -dqmk_d
        elif mode == CAP_TANK:
            qcv, dqcv, _ = orifice_flow_m3_s(pc - pt, p[P_TANK_CONNECTION_AREA_M2], cd, rho, ptr)

        # ---- chambers (cylinder.py eqs. 2.10, 2.20; fluid.py eq. 2.22)
        ar = p[P_CYLINDER_AREA_ROD_M2]
        ac = p[P_CYLINDER_AREA_CAP_M2]
        vr, vc = chamber_volumes_m3(x, ar, ac, p[P_CYLINDER_DEAD_VOLUME_ROD_M3], p[P_CYLINDER_DEAD_VOLUME_CAP_M3],
                                    p[P_CYLINDER_STROKE_M])
        el = p[P_FLUID_BULK_MODULUS_PA]
        alpha = p[P_GAS_FRACTION]
        npoly = p[P_POLYTROPIC_INDEX]
        pa = p[P_ATMOSPHERIC_PRESSURE_PA]
        er, der = effective_bulk_modulus(pr, el, alpha, npoly, pa)
        ec, dec = effective_bulk_modulus(pc, el, alpha, npoly, pa)
        qnet_r = q - ql - ar * v
        qnet_c = ac * v + ql - q - qcv + qmk
        dy[3] = pressure_rate_Pa_s(er, vr, qnet_r)
        dy[4] = pressure_rate_Pa_s(ec, vc, qnet_c)

        # ---- piston (cylinder.py eqs. 2.9, 2.18; end stops; hook piston_force)
        fh = hydraulic_force_N(pr, pc, ar, ac)
        fe, dfe_dpr, dfe_dpc, dfe_dx, dfe_dv = piston_force(pr, pc, x, v, p)
        fs, dfs_dx, dfs_dv = end_stop_force_N(x, v, p[P_CYLINDER_STROKE_M], p[P_END_STOP_STIFFNESS_N_M],
                                              p[P_END_STOP_DAMPING_N_S_M], p[P_END_STOP_SMOOTHING_M])
        m = p[P_MOVING_MASS_KG]
        dmp = p[P_CYLINDER_DAMPING_N_S_M]
        fl = p[P_LOAD_N]
        dy[5] = v
        dy[6] = piston_acceleration_m_s2(fh, fl, dmp, v, fs + fe, m)

        # ---- df/dt (only the command and the recorded speed depend on time explicitly)
        dfdt_i = dv_du * kp * wc_rate / ind
        dfdt_z = (ki + kaw * (dv_du * kp - kp)) * wc_rate
        if cascade:
            dfdt_i = dr_dpi * kp_a * wc_rate / tau_c
            dfdt_z = (ki_a + kaw * (dr_dpi - 1.0) * kp_a) * wc_rate
        dfdt_w = 0.0
        if speed_in:
            dfdt_i = 0.0
            dfdt_z = 0.0
            dfdt_w = ws_curv

        if jac is not None:
            for r in range(7):
                for c in range(7):
                    jac[r, c] = 0.0
            dv_dw = -dv_du * kp
            jac[0, 0] = (dv_di - res) / ind
            jac[0, 1] = (dv_dw - kb) / ind
            jac[0, 2] = dv_du / ind
            ddp_dw = ddrop * dq_dw
            ddp_dpr = 1.0 + ddrop * dq_dpr
            ddp_dpc = -1.0 + ddrop * dq_dpc
            jac[1, 0] = kt / jm
            jac[1, 1] = (-dtf - dtp_dw - dtp_ddp * ddp_dw) / jm
            jac[1, 3] = -dtp_ddp * ddp_dpr / jm
            jac[1, 4] = -dtp_ddp * ddp_dpc / jm
            jac[2, 0] = kaw * dv_di
            jac[2, 1] = -ki + kaw * (dv_dw + kp)
            jac[2, 2] = kaw * (dv_du - 1.0)
            if cascade:
                jac[0, 0] = -1.0 / tau_c
                jac[0, 1] = dr_dw / tau_c
                jac[0, 2] = dr_dpi / tau_c
                jac[2, 0] = 0.0
                jac[2, 1] = -ki_a + kaw * (dr_dw + kp_a)
                jac[2, 2] = kaw * (dr_dpi - 1.0)
            if speed_in:  # the drive's rows: given speed, held current and integrator
                for r in range(3):
                    for c in range(7):
                        jac[r, c] = 0.0
            gr = er / vr
            jac[3, 1] = gr * dq_dw
            jac[3, 3] = gr * (dq_dpr - dql_dpr) + der / vr * qnet_r
            jac[3, 4] = gr * (dq_dpc - dql_dpc)
            jac[3, 5] = -er * ar / (vr * vr) * qnet_r - gr * dql_dx
            jac[3, 6] = -gr * (ar + dql_dv)
            gc = ec / vc
            jac[4, 1] = -gc * dq_dw
            jac[4, 3] = gc * (dql_dpr - dq_dpr)
            jac[4, 4] = gc * (dql_dpc - dq_dpc - dqcv + dqmk) + dec / vc * qnet_c
            jac[4, 5] = ec * ac / (vc * vc) * qnet_c + gc * dql_dx
            jac[4, 6] = gc * (ac + dql_dv)
            jac[5, 6] = 1.0
            jac[6, 3] = (ar + dfe_dpr) / m
            jac[6, 4] = (-ac + dfe_dpc) / m
            jac[6, 5] = (dfs_dx + dfe_dx) / m
            jac[6, 6] = (-dmp + dfs_dv + dfe_dv) / m

        if aux is not None:
            aux[A_MOTOR_SPEED_COMMAND_RAD_S] = wc
            aux[A_CONTROLLER_OUTPUT_V] = u
            aux[A_MOTOR_VOLTAGE_V] = volt
            aux[A_SUPPLY_CURRENT_A] = supply_current_A(volt, i_drive, vs)
            aux[A_MOTOR_TORQUE_NM] = kt * i_drive
            aux[A_MOTOR_FRICTION_TORQUE_NM] = tf
            aux[A_PUMP_TORQUE_NM] = tp
            aux[A_PUMP_FLOW_M3_S] = q
            aux[A_PUMP_PRESSURE_DIFFERENCE_PA] = dp_pump
            aux[A_PUMP_OUTLET_PRESSURE_PA] = pr + drop
            aux[A_PIPE_PRESSURE_DROP_PA] = drop
            aux[A_FLOW_LEAK_M3_S] = ql
            aux[A_FLOW_CHECK_CAP_M3_S] = qcv
            aux[A_FLOW_CHECK_ROD_M3_S] = qmk
            aux[A_HYDRAULIC_FORCE_N] = fh
            aux[A_FRICTION_FORCE_N] = -fe
            aux[A_END_STOP_FORCE_N] = fs
            aux[A_BULK_MODULUS_ROD_PA] = er
            aux[A_BULK_MODULUS_CAP_PA] = ec
            aux[A_VOLUME_ROD_M3] = vr
            aux[A_VOLUME_CAP_M3] = vc
            aux[A_FLOW_COMPRESSION_ROD_M3_S] = qnet_r
            aux[A_FLOW_COMPRESSION_CAP_M3_S] = qnet_c
            aux[A_ACCELERATION_M_S2] = dy[6]
            # power flow: electrical in = sum of the terms below (energy balance)
            aux[A_POWER_ELECTRICAL_W] = electrical_power_W(volt, i_drive)
            aux[A_POWER_MOTOR_COPPER_W] = res * i_drive * i_drive
            aux[A_POWER_MOTOR_INDUCTANCE_W] = ind * i_drive * dy[0]
            aux[A_POWER_MOTOR_CONVERSION_W] = (kb - kt) * i_drive * w
            aux[A_POWER_MOTOR_KINETIC_W] = jm * w * dy[1]
            aux[A_POWER_MOTOR_FRICTION_W] = tf * w
            aux[A_POWER_PUMP_SHAFT_W] = tp * w
            aux[A_POWER_PUMP_HYDRAULIC_W] = q * dp_pump
            aux[A_POWER_PUMP_LOSS_W] = tp * w - q * dp_pump
            aux[A_POWER_PIPE_LOSS_W] = q * drop
            aux[A_POWER_LEAK_LOSS_W] = ql * (pr - pc)
            aux[A_POWER_CHECK_VALVE_LOSS_W] = qcv * (pc - pt) + qmk * (pt - pc)
            aux[A_POWER_TANK_W] = (qcv - qmk) * pt
            aux[A_POWER_COMPRESSION_W] = pr * qnet_r + pc * qnet_c
            aux[A_POWER_CYLINDER_INPUT_W] = q * (pr - pc)
            aux[A_POWER_PISTON_KINETIC_W] = m * v * dy[6]
            aux[A_POWER_DAMPING_W] = dmp * v * v
            aux[A_POWER_FRICTION_W] = -fe * v
            aux[A_POWER_END_STOP_W] = -fs * v
            aux[A_POWER_LOAD_W] = fl * v
            aux[A_DRIVE_CURRENT_A] = i_drive
        return dfdt_i, dfdt_w, dfdt_z

    # The body is inlined (numba IR) into each compiled caller below.  A call between
    # compiled functions that takes arrays makes the caller increment and decrement
    # their reference counts around it (the call may fail, and numba prunes the pair
    # only when no failure path lies between them): two atomic operations per array
    # and call, which were a fifth of the integrator's time.  The body makes no such
    # call (its helpers are inlined too), so its callers carry no reference counting.
    body = closure_kernel(evaluate, inline=True)

    def evaluate(t, t_region, y, p, dy, jac, aux):
        return body(t, t_region, y, p, dy, jac, aux)

    def lift_rhs(t, t_seg, y, p, dy):
        """``dy = f(t, y; p)`` (the integrator's ``fun``)."""
        body(t, t_seg, y, p, dy, None, None)

    def lift_jacobian(t, t_seg, y, p, dy, dfdy, dfdt):
        """``f``, ``df/dy`` and ``df/dt`` in one evaluation (the integrator's ``jac``)."""
        dfi, dfw, dfz = body(t, t_seg, y, p, dy, dfdy, None)
        for c in range(dfdt.shape[0]):
            dfdt[c] = 0.0
        dfdt[0] = dfi
        dfdt[1] = dfw
        dfdt[2] = dfz

    def signal_table(t_eval, states, p, breaks, table, out_dy):
        """Time, states and derived signals into the rows of ``table``; state
        derivatives into ``out_dy`` unless it has no rows.  One pass: each row is
        written once."""
        n = states.shape[1]
        y = np.empty(n)
        dy = np.empty(n)
        aux = np.empty(table.shape[1] - 1 - n)
        nb = breaks.shape[0]
        with_dy = out_dy.shape[0] > 0
        for k in range(t_eval.shape[0]):
            t = t_eval[k]
            t_region = t
            for j in range(nb):
                if abs(t - breaks[j]) <= 1e-12 * max(1.0, t):
                    t_region = breaks[j] + 1e-9
            table[k, 0] = t
            for c in range(n):
                y[c] = states[k, c]
                table[k, 1 + c] = y[c]
            evaluate(t, t_region, y, p, dy, None, aux)
            for c in range(aux.shape[0]):
                table[k, 1 + n + c] = aux[c]
            if with_dy:
                for c in range(n):
                    out_dy[k, c] = dy[c]

    evaluate = closure_kernel(evaluate)
    signal_table = closure_kernel(signal_table)

    def signal_batch(T, OUT, n_eval, P, B, n_breaks, TABLE):
        """``signal_table`` for every member of a batch (:func:`hafo_id.circuit.simulate_batch`'s
        arrays; ``TABLE`` is m x n x columns), in parallel threads: the pass costs
        about what the integration does and would otherwise run after it in one thread."""
        no_dy = np.empty((0, OUT.shape[2]))
        for j in prange(P.shape[0]):
            k = n_eval[j]
            signal_table(T[j, :k], OUT[j, :k], P[j], B[j, :n_breaks[j]], TABLE[j, :k], no_dy)

    return Circuit(layout, evaluate, closure_kernel(lift_rhs), closure_kernel(lift_jacobian),
                   signal_table, closure_kernel(signal_batch, parallel=True))


@lru_cache(maxsize=16)
def circuit_for(layout: ModelLayout) -> Circuit:
    """The circuit of ``layout`` (built once per process and layout)."""
    return make_circuit(layout)


def circuit() -> Circuit:
    """The circuit of the registry's current term effects."""
    from hafo_id.circuit.packing import current_layout

    return circuit_for(current_layout())


def evaluate(t, t_region, y, p, dy, jac=None, aux=None):
    """The current circuit's ``evaluate`` (see :class:`Circuit`), for calls from Python
    (the scipy reference path, tests).

    Returns
    -------
    tuple of float
        The components of ``df/dt`` that can be non-zero (current, speed, integrator).
    """
    c = circuit()
    from hafo_id.circuit.packing import check_vector

    check_vector(p, c.layout)
    return c.evaluate(t, t_region, y, p, dy, jac, aux)

