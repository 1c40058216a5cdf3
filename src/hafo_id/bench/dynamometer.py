"""Virtual motor dynamometer (thesis section 2.4.1).

The maxon EC 45 flat motor with its integrated 1-Q speed controller runs at a
commanded speed while a hysteresis dynamometer applies a staircase of brake
torques (ramped between steps, each held for the dwell).  The speed controller is
a PI loop on the speed error that commands motor current, with

- a proportional current-limit clamp ``i <= I_lim + g (w_cmd - w)`` (so beyond
  the limit the speed sags until the extra speed error buys the missing torque),
- a voltage limit ``u <= m_dir * V_terminal`` whose effective modulation differs by
  direction (Hall-sensor timing offset: commutation is late in cw, early in ccw),
- conditional-integration anti-windup, one quadrant only (``i >= 0``).

Motor: ``J dw/dt = k i - T_c - b w - T_brake``; quasi-static winding
``u = k w + R i`` (L/R = 0.7 ms is far below the 10 ms sample period).  Supply:
``V_term I_s = V_term I_q + u i``, ``V_term = V_0 - R_s I_s``.  The dynamometer
records shaft speed, brake torque, supply voltage and supply current.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from hafo_id.bench.instruments import draw_gain_errors, measure, sample_times, smoothstep
from hafo_id.bench.truth import (
    ChannelSpec,
    Effects,
    MotorTruth,
    default_dyno_channels,
    truth_document,
)
from hafo_id.bench.writer import BenchRecord, BenchRun
from hafo_id.io.units import OZIN_NM, RPM_RAD_S

MECHANISMS = {
    "motor": "DC-equivalent brushless motor: k_t i = T_load + T_c + b w (SI k_e = k_t); "
             "winding u = k_e w + R i with R = R_motor + R_drive.",
    "speed_controller": "PI speed loop commanding current; anti-windup by conditional integration; "
                        "one quadrant (i >= 0).",
    "current_limit": "proportional current-limit clamp i <= I_lim + g (w_cmd - w): above the limit the speed sags "
                     "until the speed error buys the missing torque, giving a steady but lower speed (the drive can no "
                     "longer hold speed at the 20 oz in step).",
    "voltage_limit": "effective maximum output voltage u_max = m_dir V_terminal; the Hall-sensor timing offset makes "
                     "commutation late in cw and early in ccw, lumped as a lower effective modulation in cw: max speed "
                     "about 4500 rpm cw versus about 5000 rpm ccw at 24 V.",
    "electronics": "quiescent supply current I_q of the integrated electronics; supply power V I_s = V I_q + u i.",
    "supply": "bench supply with series resistance: terminal voltage sags with current.",
    "dynamometer": "hysteresis brake torque follows the programmed staircase through a smooth ramp and a first-order "
                   "torque loop; residual drag at zero excitation.",
}


@dataclass
class DynoProtocol:
    speeds_rpm: tuple[float, ...] = (900, 1400, 2000, 3000, 4950)
    torques_ozin: tuple[float, ...] = (5, 10, 15, 20)
    directions: tuple[str, ...] = ("cw", "ccw")
    dwell_s: float = 2.0
    lead_in_s: float = 1.5
    pre_roll_s: float = 1.0
    sample_rate_hz: float = 100.0
    sim_rate_hz: float = 2000.0
    jitter_std_s: float = 1e-4
    date: str = "2012-06-12"
    channels: dict[str, ChannelSpec] = field(default_factory=default_dyno_channels)


def _brake_command(t: np.ndarray, protocol: DynoProtocol, truth: MotorTruth) -> np.ndarray:
    torques = [truth.brake_residual_torque] + [max(v * OZIN_NM, truth.brake_residual_torque)
                                               for v in protocol.torques_ozin]
    cmd = np.full_like(t, torques[0])
    step = truth.brake_ramp_s + protocol.dwell_s
    for k in range(1, len(torques)):
        t0 = protocol.lead_in_s + (k - 1) * step
        cmd = cmd + (torques[k] - torques[k - 1]) * smoothstep((t - t0) / truth.brake_ramp_s)
    return cmd


def _integrate_py(brake_cmd, dt, k, R, J, m, w_cmd, kp, ki, a_brake, i_lim, g_lim, v0, r_s, i_q, t_c, b):
    n = len(brake_cmd)
    w_out = np.empty(n)
    tb_out = np.empty(n)
    v_out = np.empty(n)
    is_out = np.empty(n)
    w = w_cmd
    integ = (brake_cmd[0] + t_c + b * w) / k
    tb = brake_cmd[0]
    i_s = 1.0
    for j in range(n):
        tb = a_brake * tb + (1.0 - a_brake) * brake_cmd[j]
        e = w_cmd - w
        i_pi = kp * e + integ
        i_clamp = i_lim + g_lim * max(e, 0.0)
        limited = i_pi > i_clamp
        i_cmd = min(i_pi, i_clamp)
        if i_cmd < 0.0:
            i_cmd = 0.0
            limited = True
        v_term = v0 - r_s * i_s
        u_max = m * v_term
        u = k * w + R * i_cmd
        if u > u_max:
            i = max((u_max - k * w) / R, 0.0)
            u = k * w + R * i
            limited = True
        else:
            i = i_cmd
        if not (limited and e > 0.0):
            integ += ki * e * dt
        i_s = i_q + u * i / max(v_term, 1.0)
        friction = t_c * math.tanh(w / 0.5) + b * w
        brake = tb * math.tanh(w / 0.5)
        w = max(w + (k * i - friction - brake) / J * dt, 0.0)
        w_out[j] = w
        tb_out[j] = tb
        v_out[j] = v0 - r_s * i_s
        is_out[j] = i_s
    return w_out, tb_out, v_out, is_out


try:  # the loop is ~10^5 steps per run: compiled when numba is there
    import numba

    _integrate = numba.njit(cache=True)(_integrate_py)
except ImportError:  # pragma: no cover
    _integrate = _integrate_py


def simulate_run(truth: MotorTruth, protocol: DynoProtocol, speed_cmd_rpm: float,
                 direction: str) -> dict[str, np.ndarray]:
    """Noise-free fine-grid simulation of one run: time (from the start of recording),
    speed, brake torque, terminal voltage and supply current, all SI."""
    dt = 1.0 / protocol.sim_rate_hz
    n_steps = len(protocol.torques_ozin)
    duration = protocol.lead_in_s + n_steps * (truth.brake_ramp_s + protocol.dwell_s)
    t = np.arange(-protocol.pre_roll_s, duration + 2 * dt, dt)
    brake_cmd = _brake_command(np.maximum(t, 0.0), protocol, truth)
    m = truth.modulation_max_cw if direction == "cw" else truth.modulation_max_ccw
    w_out, tb_out, v_out, is_out = _integrate(
        brake_cmd,
        dt,
        truth.torque_constant,
        truth.resistance,
        truth.inertia_rotor + truth.inertia_dyno,
        m,
        speed_cmd_rpm * RPM_RAD_S,
        truth.speed_kp,
        truth.speed_kp / truth.speed_ti,
        math.exp(-dt / truth.brake_tau_s),
        truth.current_limit,
        truth.current_limit_droop,
        truth.supply_voltage,
        truth.supply_resistance,
        truth.quiescent_current,
        truth.friction_coulomb,
        truth.friction_viscous,
    )
    keep = t >= 0.0
    return {"time_s": t[keep], "speed_rad_s": w_out[keep], "torque_Nm": tb_out[keep], "voltage_V": v_out[keep],
            "current_A": is_out[keep]}


def record_dynamometer(
    truth: MotorTruth | None = None,
    protocol: DynoProtocol | None = None,
    seed: int = 0,
    dataset_id: str = "dyno-bench",
    effects: Effects | None = None,
) -> BenchRecord:
    """Record a dynamometer dataset (one run per direction and commanded speed)."""
    truth = truth or MotorTruth()
    protocol = protocol or DynoProtocol()
    effects = effects or Effects()
    ss = np.random.SeedSequence([int(seed), 1])
    runs_plan = [(d, s) for d in protocol.directions for s in protocol.speeds_rpm]
    children = ss.spawn(1 + len(runs_plan))
    rng0 = np.random.default_rng(children[0])
    gains = draw_gain_errors(protocol.channels, rng0)
    ch = protocol.channels
    runs: list[BenchRun] = []
    for (direction, speed), child in zip(runs_plan, children[1:], strict=True):
        rng = np.random.default_rng(child)
        sim = simulate_run(truth, protocol, speed, direction)
        duration = float(sim["time_s"][-1]) - 2.0 / protocol.sim_rate_hz
        ts = sample_times(duration, protocol.sample_rate_hz, rng, protocol.jitter_std_s, effects.jitter)

        def at(key: str, ts: np.ndarray = ts, sim: dict = sim) -> np.ndarray:
            return np.interp(ts, sim["time_s"], sim[key])

        cols = {
            "time_s": ts,
            ch["speed"].column: measure(ts, at("speed_rad_s") / RPM_RAD_S, ch["speed"], rng, effects, gains["speed"],
                                        nonnegative=True),
            ch["torque"].column: measure(ts, at("torque_Nm") / OZIN_NM, ch["torque"], rng, effects, gains["torque"]),
            ch["voltage"].column: measure(ts, at("voltage_V"), ch["voltage"], rng, effects, gains["voltage"]),
            ch["current"].column: measure(ts, at("current_A"), ch["current"], rng, effects, gains["current"],
                                          nonnegative=True),
        }
        decimals = {"time_s": 4} | {c.column: c.decimals for c in ch.values()}
        name = f"{direction}_{int(round(speed)):04d}"
        meta = {"file": f"{name}.csv", "direction": direction,
                "speed_command_rpm": float(speed) if speed % 1 else int(speed)}
        runs.append(BenchRun(name=name, meta=meta, columns=cols, decimals=decimals))
    metadata = {
        "description": "Virtual dynamometer record (hafo-id bench): maxon EC 45 flat 50 W "
        "with integrated 1-Q speed controller "
        "at five commanded speeds through a staircase of brake torques, both directions (thesis section 2.4.1).",
        "date": datetime.date.fromisoformat(protocol.date),
        "source": f"hafo_id.bench.dynamometer, seed {int(seed)}; "
                  "emulated Magtrol HD-710 dynamometer, 24 V bench supply",
        "motor": {"model": "maxon EC 45 flat 50 W, 370426", "nominal_voltage_V": 24},
        "supply_voltage_V": truth.supply_voltage if truth.supply_voltage % 1 else int(truth.supply_voltage),
        "torque_program_ozin": [float(v) if v % 1 else int(v) for v in protocol.torques_ozin],
        "dwell_s": protocol.dwell_s if protocol.dwell_s % 1 else int(protocol.dwell_s),
        "sample_rate_Hz": protocol.sample_rate_hz if protocol.sample_rate_hz % 1 else int(protocol.sample_rate_hz),
    }
    derived = motor_derived(truth)
    proto_doc = {k: v for k, v in asdict(protocol).items() if k != "channels"}
    truth_doc = truth_document(dataset_id, "dynamometer", int(seed), truth, ch, effects, MECHANISMS, proto_doc, derived)
    truth_doc["gain_errors"] = gains
    return BenchRecord(id=dataset_id, kind="dynamometer", metadata=metadata, runs=runs, truth=truth_doc)


def motor_derived(truth: MotorTruth) -> dict[str, dict]:
    """Quantities implied by the truth (for comparing with identified values)."""
    k = truth.torque_constant
    w_ref = 3000 * RPM_RAD_S
    knee = k * truth.current_limit - truth.friction_coulomb - truth.friction_viscous * w_ref
    out = {
        "resistance": {"value": truth.resistance, "unit": "ohm",
                       "description": "R_motor + R_drive (what the fit sees)"},
        "u_max_cw_24V": {"value": truth.modulation_max_cw * 24.0, "unit": "V",
                         "description": "effective maximum motor voltage cw at 24 V"},
        "u_max_ccw_24V": {"value": truth.modulation_max_ccw * 24.0, "unit": "V",
                          "description": "effective maximum motor voltage ccw at 24 V"},
        "max_continuous_torque": {"value": knee, "unit": "N m", "description": "k_t I_lim - T_c - b w at 3000 rpm"},
    }
    for d, mm in (("cw", truth.modulation_max_cw), ("ccw", truth.modulation_max_ccw)):
        t_load = 5 * OZIN_NM
        i = (t_load + truth.friction_coulomb) / k
        # voltage-limited speed at the 5 oz in step, ignoring supply sag
        w = (mm * 24.0 - truth.resistance * i) / (k + truth.resistance * truth.friction_viscous / k)
        out[f"max_speed_{d}_5ozin"] = {"value": w / RPM_RAD_S, "unit": "rpm",
                                       "description": "voltage-limited speed at 5 oz in (about, without supply sag)"}
    return out
