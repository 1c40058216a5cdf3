"""The lift-test plant: an emulated lift rig written apart from the model.

This is the hardware the lab's lift tests (thesis §2.5, Fig. 2.8) are recorded on,
written in its own physical terms and integrated by scipy.  It never imports the
project's model (``circuit``, ``effects``, ``solvers``, ``components``,
``parameters``) or its identification (``identify``, ``diagnose``); it shares only the
motor drive (``MotorTruth``) and the pump (``PumpTruth``, ``pump_flow``,
``pump_torque``) with the dynamometer and pump-stand benches, so that one drawn
hardware set gives matching characterisation records.

What it has that the thesis's model lacks (docs/plant-truth.md says why and how big):

- the hanging weight moves with the piston (its inertia);
- seal friction as a cylinder seal is built: a preload, a part proportional to the
  pressure each seal holds, a Stribeck breakaway and a viscous part that follows
  the oil's viscosity; the piston sticks on the end stop until the breakaway force
  is overcome (a stick phase, not a regularised law);
- the pump-to-rod line as a distributed line: ``n`` segments, each with the oil
  column's inertance, its laminar (Hagen–Poiseuille, with a Blasius correction above
  the critical Reynolds number) resistance and the compliance of oil, tube wall and
  gas;
- free gas in every volume (line included), compressed polytropically; between
  runs the gas dissolves in the oil that was held under pressure (Henry's law with a
  first-order absorption), so the gas content falls along the test session;
- the piston seal's film leakage, whose film thickness grows with sliding speed
  (soft-EHL power law) and the oil's viscosity; optionally a scored-bore laminar
  by-pass;
- check valves as spring-loaded poppets: a cracking pressure (spring preload over
  seat area), a regulation range to full lift and a seat leak;
- the drive of the dynamometer bench (the same ``MotorTruth``: PI on measured
  speed commanding current, with the thesis's "P 0.09, I 0.75" read here as a
  current command, A per rad/s and A per rad: see docs/plant-truth.md; current-limit
  clamp with droop; voltage headroom) with back-calculation anti-windup and a
  supply-current limit, fed by a battery with internal resistance;
- a manifold carry-over: a fraction of the displaced volume swept back to the inlet
  (a speed-proportional flow loss of the orthosis's manifold, which the pump stand,
  with the pump's own port block, does not see);
- oil temperature, and so viscosity, from run to run: the losses of each run heat
  the oil, the rig cools between runs, and an external warming (a rig that is warming
  up) may add to it.

Units: SI inside; lab units only where the instruments record (``bench/lift_plant``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from hafo_id.bench.pump_stand import pump_flow, pump_torque
from hafo_id.bench.truth import MotorTruth, PumpTruth, _f
from hafo_id.io.units import INCH_M, LBF_N, PSI_PA, RPM_RAD_S

GRAVITY_M_S2 = 9.80665
ATMOSPHERE_PA = 101325.0


@dataclass
class LiftRigTruth:
    """The lift rig's hardware other than motor and pump (SI)."""

    bore_m: float = _f(1.0625 * INCH_M, "m", "cylinder bore (Bimba H-09: 1-1/16 in)")
    rod_diameter_m: float = _f(9.837e-3, "m", "rod diameter (gives Table 2.3's rod-side area 0.000496 m2)")
    stroke_m: float = _f(0.0508, "m", "stroke available in the lift test")
    piston_mass_kg: float = _f(0.06, "kg", "piston and rod")
    dead_volume_cap_m3: float = _f(100e-6, "m3", "cap chamber at full extension, fittings, pump inlet passages")
    dead_volume_rod_m3: float = _f(100e-6, "m3", "rod chamber at full extension and fittings (line excluded)")
    manifold_volume_m3: float = _f(2e-6, "m3", "pump outlet passages before the line")
    line_length_m: float = _f(0.3, "m", "pump-to-rod-port tubing")
    line_diameter_m: float = _f(2.4e-3, "m", "tubing inner diameter")
    line_wall_m: float = _f(0.8e-3, "m", "tubing wall thickness (copper)")
    line_youngs_modulus_Pa: float = _f(117e9, "Pa", "tubing wall Young's modulus (copper)")
    line_segments: int = _f(4, "1", "lumped segments of the distributed line")
    critical_reynolds: float = _f(2300.0, "1", "laminar-turbulent transition in the line")
    oil_bulk_modulus_Pa: float = _f(1.6e9, "Pa", "bulk modulus of the gas-free oil")
    # gas
    free_gas_fraction: float = _f(0.0035, "1", "free gas volume / oil volume at atmospheric pressure, at the start of the session")
    gas_polytropic_index: float = _f(1.2, "1", "polytropic index of the gas bubbles")
    gas_absorption_time_s: float = _f(15.0, "s", "time constant of gas dissolving in oil held under pressure (Henry's law)")
    gas_release_time_s: float = _f(3600.0, "s", "time constant of dissolved gas coming out at atmospheric pressure")
    gas_floor_fraction: float = _f(0.0, "1", "free gas that does not dissolve (trapped pockets)")
    # seals
    friction_preload_N: float = _f(12.0, "N", "seal preload friction (piston and rod seals at zero pressure)")
    friction_piston_seal_m2: float = _f(2.0e-6, "N/Pa", "piston-seal friction per pressure difference it holds")
    friction_rod_seal_m2: float = _f(1.0e-6, "N/Pa", "rod-seal friction per rod-chamber gauge pressure")
    friction_breakaway_ratio: float = _f(1.4, "1", "static / kinetic friction (Stribeck)")
    friction_stribeck_speed_m_s: float = _f(0.004, "m/s", "Stribeck velocity")
    friction_viscous_N_s_m: float = _f(60.0, "N s/m", "viscous seal friction at the reference viscosity")
    seal_film_m: float = _f(34.5e-6, "m", "piston-seal effective gap at the reference sliding speed and viscosity")
    seal_film_reference_speed_m_s: float = _f(0.02, "m/s", "reference sliding speed of seal_film_m")
    seal_film_exponent: float = _f(0.3, "1", "film thickness ~ (viscosity x speed)^n (soft-EHL)")
    seal_land_m: float = _f(1.5e-3, "m", "axial length of the seal's sealing land")
    bypass_gap_m: float = _f(0.0, "m", "radial depth of a scored-bore by-pass (laminar cross-piston leak); 0: none")
    bypass_land_m: float = _f(5e-3, "m", "axial length of the by-pass channel")
    bypass_width_m: float = _f(1e-3, "m", "circumferential width of the by-pass channel")
    # valves (spring-loaded poppets)
    cap_valve_cracking_Pa: float = _f(125 * PSI_PA, "Pa", "cap-side check valve: spring preload / seat area")
    cap_valve_full_lift_Pa: float = _f(35 * PSI_PA, "Pa", "pressure above cracking for full lift (spring rate)")
    cap_valve_seat_m: float = _f(3.2e-3, "m", "poppet seat diameter")
    cap_valve_max_lift_m: float = _f(0.8e-3, "m", "poppet stroke")
    cap_valve_seat_leak_m3_s_Pa: float = _f(2e-14, "m3/(s Pa)", "closed-seat leakage conductance")
    makeup_valve_cracking_Pa: float = _f(1 * PSI_PA, "Pa", "make-up valve (tank to cap side) cracking pressure")
    makeup_valve_full_lift_Pa: float = _f(5 * PSI_PA, "Pa", "make-up valve regulation range")
    valve_discharge_coefficient: float = _f(0.65, "1", "poppet discharge coefficient (turbulent)")
    valve_critical_flow_number: float = _f(0.2, "1", "sqrt of the critical Reynolds-like pressure ratio: laminar below")
    # pump in the orthosis manifold
    manifold_carryover: float = _f(0.0, "1", "fraction of the displaced volume swept back to the inlet by the manifold")
    pump_inertia_kg_m2: float = _f(2.0e-6, "kg m2", "pump barrel and coupling inertia")
    # supply
    battery_voltage_V: float = _f(23.0, "V", "battery open-circuit voltage")
    battery_resistance_ohm: float = _f(0.08, "ohm", "battery and lead resistance")
    supply_current_limit_A: float = _f(8.0, "A", "drive's supply-current limit (battery protection)")
    # heat
    oil_heat_capacity_J_K: float = _f(450.0, "J/K", "oil, cylinder and line heat capacity")
    heat_conductance_W_K: float = _f(0.8, "W/K", "heat loss to ambient")
    ambient_temperature_degC: float = _f(24.0, "degC", "ambient")
    initial_temperature_degC: float = _f(30.0, "degC", "oil temperature at the first run")
    external_warming_K_per_run: float = _f(0.0, "K", "oil warming from outside per run (a rig warming up)")
    pause_between_runs_s: float = _f(90.0, "s", "pause between runs (weights changed, oil at rest)")

    @property
    def area_cap_m2(self) -> float:
        return math.pi * self.bore_m**2 / 4

    @property
    def area_rod_m2(self) -> float:
        return self.area_cap_m2 - math.pi * self.rod_diameter_m**2 / 4


@dataclass
class RunConditions:
    """What differs from run to run: the command, the weight, the oil's state."""

    speed_command_rpm: float
    load_lbf: float
    command_start_s: float
    duration_s: float
    temperature_degC: float
    free_gas_fraction: float


def _seat_ramp(u: float, width: float) -> float:
    """``max(u, 0)`` as an elastomer seat makes it: contact eases off over ``width``
    (softplus), so the poppet's lift has no corner at the cracking pressure."""
    z = u / width
    if z > 30.0:
        return u
    if z < -30.0:
        return 0.0
    return width * math.log1p(math.exp(z))


def _poppet_flow(dp, cracking, full_lift, seat_d, max_lift, cd, flow_number, seat_leak, rho):
    """Flow through a spring-loaded poppet check valve for the pressure ``dp`` across it.

    Lift is proportional to the pressure above cracking (spring rate), up to the
    stroke (both ends eased over 1 % of the regulation range by the soft seat and
    the stop); the flow area is the seat's curtain area ``pi d h``; turbulent
    ``C_d A sqrt(2 dp / rho)`` above a transition pressure set by the critical flow
    number, laminar (linear in ``dp``) below it; plus the seat leak, laminar and
    present at every pressure.
    """
    u = (dp - cracking) / full_lift
    frac = _seat_ramp(u, 0.01) - _seat_ramp(u - 1.0, 0.01)
    area = math.pi * seat_d * max_lift * frac
    q = seat_leak * dp
    if area > 0.0:
        dp_t = (flow_number**2) * 1e5
        if abs(dp) > dp_t:
            q += cd * area * math.copysign(math.sqrt(2.0 * abs(dp) / rho), dp)
        else:
            q += cd * area * math.sqrt(2.0 * dp_t / rho) * dp / dp_t
    return q


class LiftRig:
    """One drawn lift rig: motor drive, pump, line, cylinder, valves, oil."""

    def __init__(self, rig: LiftRigTruth, motor: MotorTruth, pump: PumpTruth):
        self.rig, self.motor, self.pump = rig, motor, pump
        n = int(rig.line_segments)
        self.n = n
        a_line = math.pi * rig.line_diameter_m**2 / 4
        self.a_line = a_line
        self.seg_len = rig.line_length_m / n
        self.seg_vol = a_line * self.seg_len
        self.inertance = pump.density * self.seg_len / a_line
        # tube wall compliance: dV/V per Pa of a thin-walled tube, d / (E t)
        self.wall_compliance = rig.line_diameter_m / (rig.line_youngs_modulus_Pa * rig.line_wall_m)
        # state layout
        self.i_w, self.i_z = 0, 1
        self.i_p = 2  # p_0 .. p_{n-1}: pump outlet node and interior nodes
        self.i_q = 2 + n  # q_1 .. q_n
        self.i_pr = 2 + 2 * n
        self.i_pc = self.i_pr + 1
        self.i_x = self.i_pc + 1
        self.i_v = self.i_x + 1
        self.size = self.i_v + 1

    # ------------------------------------------------------------------ oil
    def viscosity_m2_s(self, temperature_degC: float) -> float:
        return float(self.pump.viscosity(temperature_degC))

    def compliance(self, volume_m3: float, p_gauge: float, gas: float, wall: float = 0.0) -> float:
        """dV/dp of a volume of oil with free gas (m3/Pa): liquid, wall and gas.

        The gas occupies ``gas * V`` at atmospheric pressure and is compressed
        polytropically, ``V_g = V_g0 (p_a / p_abs)^(1/n)``.
        """
        rig = self.rig
        p_abs = max(p_gauge + ATMOSPHERE_PA, 0.05 * ATMOSPHERE_PA)
        n = rig.gas_polytropic_index
        v_g0 = gas * volume_m3
        c_gas = v_g0 * (ATMOSPHERE_PA ** (1.0 / n)) / (n * p_abs ** (1.0 + 1.0 / n))
        return volume_m3 * (1.0 / rig.oil_bulk_modulus_Pa + wall) + c_gas

    # ------------------------------------------------------------------ seals
    def seal_leak_m3_s(self, dp: float, v: float, nu: float) -> tuple[float, float]:
        """Cross-piston leakage rod -> cap for ``dp = p_R - p_C``, (seal film, by-pass),
        each plane-Poiseuille through its gap, ``w h^3 dp / (12 mu L)``."""
        rig = self.rig
        mu = nu * self.pump.density
        mu_ref = self.pump.viscosity_ref * self.pump.density
        u = max(abs(v), 1e-6) / rig.seal_film_reference_speed_m_s
        h = rig.seal_film_m * (u * mu / mu_ref) ** rig.seal_film_exponent
        circumference = math.pi * rig.bore_m
        q_film = circumference * h**3 * dp / (12.0 * mu * rig.seal_land_m)
        q_bypass = rig.bypass_width_m * rig.bypass_gap_m**3 * dp / (12.0 * mu * rig.bypass_land_m)
        return q_film, q_bypass

    def friction_kinetic_N(self, p_r: float, p_c: float, v: float, nu: float, direction: int) -> float:
        """Seal friction while sliding in ``direction`` (+1 up, -1 down): preload +
        pressure parts, with the Stribeck rise towards breakaway at low speed, plus the
        viscous part.  The sign is the sliding phase's, not ``sign(v)``: the phase
        ends (the piston sticks) when ``v`` reaches zero, so the law stays smooth."""
        rig = self.rig
        f_c = (rig.friction_preload_N + rig.friction_piston_seal_m2 * abs(p_r - p_c)
               + rig.friction_rod_seal_m2 * max(p_r, 0.0))
        stribeck = 1.0 + (rig.friction_breakaway_ratio - 1.0) * math.exp(-((v / rig.friction_stribeck_speed_m_s) ** 2))
        visc = rig.friction_viscous_N_s_m * nu / self.pump.viscosity_ref
        return direction * f_c * stribeck + visc * v

    def friction_breakaway_N(self, p_r: float, p_c: float) -> float:
        rig = self.rig
        f_c = (rig.friction_preload_N + rig.friction_piston_seal_m2 * abs(p_r - p_c)
               + rig.friction_rod_seal_m2 * max(p_r, 0.0))
        return rig.friction_breakaway_ratio * f_c

    # ------------------------------------------------------------------ drive
    def drive(self, w: float, z: float, w_cmd: float):
        """Motor current, supply current, the PI's own command, the command the limits
        let through (as a current) and the speed error.

        The PI commands current from the speed error; the current is clamped by the
        limiter (``I_lim + g e``), by the voltage headroom of the battery's terminal
        voltage and by the supply-current limit (``u i / V + I_q <= I_s,max``)."""
        m = self.motor
        rig = self.rig
        e = w_cmd - w
        i_pi = m.speed_kp * e + z
        i_cmd = max(min(i_pi, m.current_limit + m.current_limit_droop * max(e, 0.0)), 0.0)
        k, r = m.torque_constant, m.resistance
        v_term = rig.battery_voltage_V
        i = i_cmd
        for _ in range(3):  # terminal voltage <-> supply current fixed point
            u_max = m.modulation_max_cw * v_term
            i = i_cmd
            if k * w + r * i > u_max:
                i = max((u_max - k * w) / r, 0.0)
            p_max = (rig.supply_current_limit_A - m.quiescent_current) * v_term
            if (k * w + r * i) * i > p_max:
                i = (-k * w + math.sqrt((k * w) ** 2 + 4.0 * r * p_max)) / (2.0 * r)
            u = k * w + r * i
            i_s = m.quiescent_current + u * i / max(v_term, 1.0)
            v_term = rig.battery_voltage_V - rig.battery_resistance_ohm * i_s
        return i, i_s, i_pi, i, e

    # ------------------------------------------------------------------ right-hand side
    def rhs(self, y: np.ndarray, cond: RunConditions, t: float, phase: int) -> tuple[np.ndarray, dict]:
        """Derivatives; ``phase`` 0 while the piston sticks, +1 / -1 while it slides up / down."""
        rig, pump = self.rig, self.pump
        n = self.n
        nu = self.viscosity_m2_s(cond.temperature_degC)
        mu = nu * pump.density
        rho = pump.density
        gas = cond.free_gas_fraction
        w, z = y[self.i_w], y[self.i_z]
        p_nodes = y[self.i_p:self.i_p + n]
        q = y[self.i_q:self.i_q + n]
        p_r, p_c, x, v = y[self.i_pr], y[self.i_pc], y[self.i_x], y[self.i_v]
        w_cmd = cond.speed_command_rpm * RPM_RAD_S if t >= cond.command_start_s else 0.0
        # pump between cap chamber (inlet) and outlet node
        dp_pump = p_nodes[0] - p_c
        w_pos = max(w, 0.0)
        q_pump = float(pump_flow(pump, w_pos, dp_pump, nu)) - rig.manifold_carryover * pump.displacement_rad * w_pos
        t_pump = float(pump_torque(pump, w_pos, max(dp_pump, 0.0), nu)) * math.tanh(w / 0.5) if w_pos > 0 else 0.0
        if w_pos <= 0.0:
            q_pump = -float(pump.leak_hp * dp_pump / (nu * rho))  # stopped pump: its leakage only
        i, i_s, i_pi, i_applied_cmd, e = self.drive(w, z, w_cmd)
        m = self.motor
        friction_m = m.friction_coulomb * math.tanh(w / 0.5) + m.friction_viscous * w
        dw = (m.torque_constant * i - friction_m - t_pump) / (m.inertia_rotor + rig.pump_inertia_kg_m2)
        # back-calculation anti-windup (tracking time constant = the integral time):
        # the integrator is pulled back by the part of the command the limits cut off
        dz = m.speed_kp / m.speed_ti * e + (i_applied_cmd - i_pi) / m.speed_ti
        # distributed line: nodes p_0 .. p_{n-1}, segment k joins node k-1 to node k
        # (node n is the rod chamber)
        p_all = np.append(p_nodes, p_r)
        r_lam = 128.0 * mu * self.seg_len / (math.pi * rig.line_diameter_m**4)
        dq = np.empty(n)
        for k in range(n):
            re = abs(q[k]) * rig.line_diameter_m / (self.a_line * nu)
            corr = max(1.0, 0.3164 * re**0.75 / 64.0) if re > rig.critical_reynolds else 1.0
            dq[k] = (p_all[k] - p_all[k + 1] - r_lam * corr * q[k]) / self.inertance
        dp_nodes = np.empty(n)
        v_node0 = rig.manifold_volume_m3 + 0.5 * self.seg_vol
        c0 = self.compliance(v_node0, p_nodes[0], gas, self.wall_compliance * 0.5 * self.seg_vol / v_node0)
        dp_nodes[0] = (q_pump - q[0]) / c0
        for k in range(1, n):
            ck = self.compliance(self.seg_vol, p_nodes[k], gas, self.wall_compliance)
            dp_nodes[k] = (q[k - 1] - q[k]) / ck
        # cylinder chambers
        a_r, a_c = rig.area_rod_m2, rig.area_cap_m2
        v_rod = rig.dead_volume_rod_m3 + a_r * x + 0.5 * self.seg_vol
        v_cap = rig.dead_volume_cap_m3 + a_c * (rig.stroke_m - x)
        q_film, q_bypass = self.seal_leak_m3_s(p_r - p_c, v, nu)
        q_leak = q_film + q_bypass
        q_relief = _poppet_flow(p_c, rig.cap_valve_cracking_Pa, rig.cap_valve_full_lift_Pa, rig.cap_valve_seat_m,
                                rig.cap_valve_max_lift_m, rig.valve_discharge_coefficient,
                                rig.valve_critical_flow_number, rig.cap_valve_seat_leak_m3_s_Pa, rho)
        q_makeup = _poppet_flow(-p_c, rig.makeup_valve_cracking_Pa, rig.makeup_valve_full_lift_Pa, rig.cap_valve_seat_m,
                                rig.cap_valve_max_lift_m, rig.valve_discharge_coefficient,
                                rig.valve_critical_flow_number, rig.cap_valve_seat_leak_m3_s_Pa, rho)
        c_rod = self.compliance(v_rod, p_r, gas)
        c_cap = self.compliance(v_cap, p_c, gas)
        dp_r = (q[n - 1] - q_leak - a_r * v) / c_rod
        dp_c = (a_c * v + q_leak - q_pump - q_relief + q_makeup) / c_cap
        # piston and weight
        mass = rig.piston_mass_kg + cond.load_lbf * LBF_N / GRAVITY_M_S2
        weight = cond.load_lbf * LBF_N + rig.piston_mass_kg * GRAVITY_M_S2
        drive_force = a_r * p_r - a_c * p_c - weight
        if phase == 0:
            dx = dv = 0.0
        else:
            dx = v
            dv = (drive_force - self.friction_kinetic_N(p_r, p_c, v, nu, phase)) / mass
        out = np.empty(self.size)
        out[self.i_w], out[self.i_z] = dw, dz
        out[self.i_p:self.i_p + n] = dp_nodes
        out[self.i_q:self.i_q + n] = dq
        out[self.i_pr], out[self.i_pc], out[self.i_x], out[self.i_v] = dp_r, dp_c, dx, dv
        aux = {"current_motor_A": i, "current_supply_A": i_s, "torque_pump_Nm": t_pump, "flow_pump_m3_s": q_pump,
               "flow_leak_film_m3_s": q_film, "flow_leak_bypass_m3_s": q_bypass, "drive_force_N": drive_force,
               "current_clamped_A": i_pi - i_applied_cmd}
        return out, aux

    # ------------------------------------------------------------------ stick and slip
    def _net_force(self, yy: np.ndarray, cond: RunConditions) -> float:
        rig = self.rig
        weight = cond.load_lbf * LBF_N + rig.piston_mass_kg * GRAVITY_M_S2
        return rig.area_rod_m2 * yy[self.i_pr] - rig.area_cap_m2 * yy[self.i_pc] - weight

    def _event_release_up(self, cond: RunConditions, x: float):
        held_by_stop = x >= self.rig.stroke_m - 1e-12

        def ev(t, yy):
            if held_by_stop:
                return -1.0
            return self._net_force(yy, cond) - self.friction_breakaway_N(yy[self.i_pr], yy[self.i_pc])
        ev.terminal, ev.direction = True, 1
        return ev

    def _event_release_down(self, cond: RunConditions, x: float):
        held_by_stop = x <= 1e-12

        def ev(t, yy):
            if held_by_stop:
                return -1.0
            return -self._net_force(yy, cond) - self.friction_breakaway_N(yy[self.i_pr], yy[self.i_pc])
        ev.terminal, ev.direction = True, 1
        return ev

    def _event_stops(self):
        def ev(t, yy):
            return yy[self.i_v]
        ev.terminal, ev.direction = True, 0
        return ev

    def _event_extended(self):
        def ev(t, yy):
            return yy[self.i_x]
        ev.terminal, ev.direction = True, -1
        return ev

    def _event_retracted(self):
        def ev(t, yy):
            return yy[self.i_x] - self.rig.stroke_m
        ev.terminal, ev.direction = True, 1
        return ev

    # ------------------------------------------------------------------ integration
    def initial_state(self, cond: RunConditions) -> np.ndarray:
        """At rest on the extended stop, every pressure at tank (gauge zero)."""
        return np.zeros(self.size)

    def simulate(self, cond: RunConditions, output_rate_Hz: float = 1000.0, rtol: float = 1e-6) -> dict[str, np.ndarray]:
        """Integrate one run (stick on the stop, slide, stick again when the piston
        stops) and return the true signals on a fine uniform grid."""
        t_out = np.arange(int(round(cond.duration_s * output_rate_Hz)) + 1) / output_rate_Hz
        atol = np.empty(self.size)
        atol[self.i_w], atol[self.i_z] = 1e-3, 1e-5
        atol[self.i_p:self.i_p + self.n] = 10.0
        atol[self.i_q:self.i_q + self.n] = 1e-10
        atol[[self.i_pr, self.i_pc]] = 10.0
        atol[self.i_x], atol[self.i_v] = 1e-8, 1e-7
        y = self.initial_state(cond)
        t0 = 0.0
        phase = 0
        pieces: list = []
        # the command start is a discontinuity: integrate up to it first
        breaks = [cond.command_start_s, cond.duration_s]
        # stick-slip is physical (at low speed a Stribeck seal sticks and slips about a
        # hundred times a second); only switching without time passing is an error
        stalled = 0
        while t0 < cond.duration_s - 1e-12:
            if stalled > 50:
                raise RuntimeError(f"lift plant: the piston switches between sticking and sliding "
                                   f"without time passing in run {cond} (t = {t0:.6f} s)")
            t_end = next(b for b in breaks if b > t0 + 1e-12)
            if phase == 0:
                events = [self._event_release_up(cond, y[self.i_x]), self._event_release_down(cond, y[self.i_x])]
            else:
                events = [self._event_stops(), self._event_extended(), self._event_retracted()]
            def f(t, yy, ph=phase):
                return self.rhs(yy, cond, t, ph)[0]

            def jac(t, yy, f=f):
                return self._jacobian(f, t, yy, atol)

            sol = solve_ivp(f, (t0, t_end), y, method="Radau", rtol=rtol, atol=atol, events=events,
                            dense_output=True, jac=jac)
            if sol.status < 0:
                raise RuntimeError(f"lift plant: integration failed at t = {sol.t[-1]:.4f} s "
                                   f"({cond}): {sol.message}")
            pieces.append((sol.t[0], sol.t[-1], sol.sol, phase))
            y = sol.y[:, -1].copy()
            stalled = stalled + 1 if float(sol.t[-1]) - t0 < 1e-9 else 0
            t0 = float(sol.t[-1])
            if sol.status == 1:  # an event: switch between sticking and sliding
                if phase == 0:
                    phase = 1 if sol.t_events[0].size else -1
                    y[self.i_v] = phase * 1e-7
                else:
                    if sol.t_events[1].size:
                        y[self.i_x] = 0.0
                    elif sol.t_events[2].size:
                        y[self.i_x] = self.rig.stroke_m
                    phase = 0
                    y[self.i_v] = 0.0
        return self._sample(pieces, cond, t_out)

    @staticmethod
    def _jacobian(f, t: float, y: np.ndarray, atol: np.ndarray) -> np.ndarray:
        """Forward-difference Jacobian with a fixed step per state (the state's
        tolerance scale), so that states the right-hand side does not depend on (the
        piston while it sticks) leave a zero column instead of a growing step."""
        f0 = f(t, y)
        jac = np.empty((len(y), len(y)))
        for j in range(len(y)):
            h = max(1e-7 * abs(y[j]), 1e-3 * atol[j])
            yj = y.copy()
            yj[j] += h
            jac[:, j] = (f(t, yj) - f0) / h
        return jac

    def _sample(self, pieces, cond: RunConditions, t_out: np.ndarray) -> dict[str, np.ndarray]:
        ys = np.empty((self.size, len(t_out)))
        phases = np.zeros(len(t_out), dtype=int)
        for t_a, t_b, dense, phase in pieces:
            sel = (t_out >= t_a) & (t_out <= t_b)
            if sel.any():
                ys[:, sel] = dense(t_out[sel])
                phases[sel] = phase
        keys = ("current_supply_A", "torque_pump_Nm", "flow_leak_film_m3_s", "flow_leak_bypass_m3_s",
                "current_clamped_A")
        aux_out = {k: np.empty(len(t_out)) for k in keys}
        for k in range(len(t_out)):
            _, aux = self.rhs(ys[:, k], cond, float(t_out[k]), int(phases[k]))
            for key in keys:
                aux_out[key][k] = aux[key]
        return {
            "time_s": t_out,
            "motor_speed_rad_s": ys[self.i_w],
            "pressure_rod_Pa": ys[self.i_pr],
            "pressure_cap_Pa": ys[self.i_pc],
            "position_m": ys[self.i_x],
            "velocity_m_s": np.where(phases == 0, 0.0, ys[self.i_v]),
            **aux_out,
        }


@dataclass
class Hardware:
    """One drawn hardware set: the motor and drive, the pump and the lift rig."""

    motor: MotorTruth = field(default_factory=MotorTruth)
    pump: PumpTruth = field(default_factory=PumpTruth)
    rig: LiftRigTruth = field(default_factory=LiftRigTruth)


def simulate_session(hw: Hardware, plan: list[tuple[float, float]], command_start_s: float,
                     duration_s: float, output_rate_Hz: float = 1000.0):
    """The runs of one test session, in ``plan`` order (speed in rpm, load in lbf).

    The oil's state is carried from run to run:

    - free gas dissolves while the oil is held under pressure (the run's time after
      the command), ``a <- a_floor + (a - a_floor) exp(-t / tau_abs)``, and a little
      comes back out during the pause at atmospheric pressure (``tau_release``);
    - the oil is heated by the run's losses (the pump's shaft energy less the work of
      lifting the weight) and any external warming, and cools towards ambient in the
      pause (``C dT/dt = -G (T - T_amb)``).

    Returns ``[(RunConditions, signals)]``.
    """
    rig = hw.rig
    plant = LiftRig(rig, hw.motor, hw.pump)
    gas = rig.free_gas_fraction
    temp = rig.initial_temperature_degC
    out = []
    for speed, load in plan:
        cond = RunConditions(speed, load, command_start_s, duration_s, temp, gas)
        sig = plant.simulate(cond, output_rate_Hz)
        out.append((cond, sig))
        t_press = duration_s - command_start_s
        gas = rig.gas_floor_fraction + (gas - rig.gas_floor_fraction) * math.exp(-t_press / rig.gas_absorption_time_s)
        gas = gas + (rig.free_gas_fraction - gas) * (1.0 - math.exp(-rig.pause_between_runs_s / rig.gas_release_time_s))
        t = sig["time_s"]
        shaft_J = float(np.trapezoid(sig["torque_pump_Nm"] * sig["motor_speed_rad_s"], t))
        lift_J = load * LBF_N * float(sig["position_m"][-1] - sig["position_m"][0])
        temp = temp + max(shaft_J - lift_J, 0.0) / rig.oil_heat_capacity_J_K + rig.external_warming_K_per_run
        temp = rig.ambient_temperature_degC + (temp - rig.ambient_temperature_degC) * math.exp(
            -rig.heat_conductance_W_K * rig.pause_between_runs_s / rig.oil_heat_capacity_J_K)
    return out
