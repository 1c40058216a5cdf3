"""Same-code lift bench (TEST HELPER ONLY): records made by the project's own model.

It generates records the model fits exactly (e.g. to calibrate the size of residual
tests).  Never a source of bundled or benchmark records: those come from the plant,
``hafo_id.bench.lift_test`` on ``hafo_id.bench.lift_rig``.

Originally: virtual lift-test rig (thesis §2.5, Fig. 2.8).

The physics is the project's own transient model (``hafo_id.solvers.simulate``) with
a *truth*: parameter values that differ from the datasheet prototype and effects
from the registry that the thesis's model lacks.  The instruments are a linear
potentiometer on the piston and a rod-side pressure transducer, sampled as raw
voltages at 100 Hz by a 12-bit DAQ with timing jitter; their true calibrations
differ slightly from the declared ones (zero offsets and gain errors within
calibration), the signals carry noise and slow drift.

``LiftTruth`` holds the truth; ``record_lift_test`` simulates the protocol and
returns a ``BenchRecord`` in the raw-data contract; ``REFERENCE_LIFT_TRUTH`` is the
truth of the bundled dataset (see ``docs/bench.md`` for why each mechanism and
value).  Tests build datasets with other truths — an effect switched on that the
model under identification does not declare — by passing another ``LiftTruth``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hafo_id.bench.instruments import (
    coloured_noise,
    first_order_lag,
    quantise,
    random_walk,
    sample_times,
)

# the thesis's test matrix and the declared calibrations are the plant records' own
from hafo_id.bench.lift_test import (
    LOADS_LBF,
    POSITION_MM_PER_V,
    POSITION_V_AT_ZERO,
    PRESSURE_PSI_PER_V,
    PRESSURE_V_AT_ZERO,
    SPEEDS_RPM,
)
from hafo_id.bench.truth import ChannelSpec, Effects
from hafo_id.bench.writer import BenchRecord, BenchRun
from hafo_id.io.units import LBF_N, PSI_PA, RPM_RAD_S


def default_lift_channels() -> dict[str, ChannelSpec]:
    """12-bit DAQ over 0-10 V (2.44 mV); potentiometer and 0-500 psi transducer."""
    q = 10.0 / 4096
    return {
        "position": ChannelSpec("position_V", noise_std=1.0e-3, noise_corr_s=0.0, quantum=q,
                                decimals=5, offset_std=2e-3, gain_std=0.004, drift_std=2e-4),
        "pressure": ChannelSpec("pressure_V", noise_std=2.0e-3, noise_corr_s=0.02, quantum=q,
                                decimals=5, offset_std=3e-3, gain_std=0.004, drift_std=3e-4),
    }


#: the pump of the lift rig is the pump of the pump-stand bench: its volumetric
#: efficiency and its torque law (Coulomb and viscous drag, pressure friction rising
#: towards low speed; eta_mech = 1/(1 + f_inf)) as the pump stage identifies them on
#: the bundled pump-stand record (docs/bench.md), which is what the lift model takes
#: from a characterised pump (docs/model.md "Characterised parts").
BENCH_PUMP = {"pump_volumetric_efficiency": 0.992, "pump_total_efficiency": 0.992 / 1.2705,
              "pump_torque_coulomb_Nm": 0.0073, "pump_torque_viscous_Nm_s_rad": 5.73e-5,
              "pump_pressure_friction_stribeck": 0.632, "pump_friction_stribeck_speed_rad_s": 76.7}


@dataclass
class LiftTruth:
    """What the virtual lift rig really is.

    ``parameters``: overrides of the prototype parameter set (SI names of
    ``hafo_id/parameters/prototype.yaml``); ``effects``: ``{effect: {param: value}}``
    from the effects registry; ``mechanisms``: one sentence per mechanism saying
    what it stands for physically (written to the truth file).
    """

    parameters: dict[str, float] = field(default_factory=lambda: dict(BENCH_PUMP))
    effects: dict[str, dict[str, float]] = field(default_factory=dict)
    mechanisms: dict[str, str] = field(default_factory=dict)
    #: effect values that differ from run to run, by load (lbf): how the rig changed
    #: over the test session (the loads were run in increasing order)
    effects_by_load: dict[float, dict[str, dict[str, float]]] = field(default_factory=dict)
    #: time constant of the pressure transducer and its amplifier (first order): an
    #: instrument effect outside the model's effects registry (for tests)
    pressure_sensor_lag_s: float = 0.0
    duration_s: float = 2.8
    command_start_s: float = 0.5
    sample_rate_Hz: float = 100.0
    stroke_m: float = 0.0508

    def parameter_set(self):
        from hafo_id.parameters import load_parameters

        return load_parameters("prototype", {"cylinder_stroke_m": self.stroke_m, **self.parameters})

    def effects_for(self, load_lbf: float) -> dict[str, dict[str, float]]:
        """The effects of the run at ``load_lbf`` (``effects`` updated by ``effects_by_load``)."""
        out = {k: dict(v) for k, v in self.effects.items()}
        for name, values in self.effects_by_load.get(load_lbf, {}).items():
            out.setdefault(name, {}).update(values)
        return out

    def replace(self, **changes) -> LiftTruth:
        new = copy.deepcopy(self)
        for k, v in changes.items():
            setattr(new, k, v)
        return new


def simulate_run(truth: LiftTruth, speed_rpm: float, load_lbf: float, output_rate_Hz: float = 1000.0):
    """The true (noise-free) lift test of one test point, on a fine time grid."""
    from hafo_id.circuit import LiftExperiment
    from hafo_id.circuit.simulation import simulate

    exp = LiftExperiment.from_test_point(
        speed_rpm, load_lbf, command_start_s=truth.command_start_s, duration_s=truth.duration_s,
        sample_rate_Hz=output_rate_Hz,
    )
    return simulate(truth.parameter_set(), exp, truth.effects_for(load_lbf) or None).frame


def run_name(speed_rpm: float, load_lbf: float) -> str:
    return f"s{int(round(speed_rpm)):04d}_l{int(round(load_lbf)):03d}"


def record_lift_test(
    dataset_id: str,
    truth: LiftTruth,
    seed: int,
    speeds_rpm=SPEEDS_RPM,
    loads_lbf=LOADS_LBF,
    characterization: dict[str, str] | None = None,
    channels: dict[str, ChannelSpec] | None = None,
    effects: Effects | None = None,
) -> BenchRecord:
    """Record the lift-test protocol on the virtual rig (deterministic for a seed)."""
    channels = channels or default_lift_channels()
    effects = effects or Effects()
    rng = np.random.default_rng(seed)
    # true calibrations of this rig (drawn once per dataset): the declared ones are off
    # by the zero offset and gain error a careful calibration leaves
    gain = {k: float(rng.normal(0.0, channels[k].gain_std)) for k in sorted(channels)}
    zero = {k: float(rng.normal(0.0, channels[k].offset_std)) for k in sorted(channels)}
    if not effects.calibration_gain:
        gain = dict.fromkeys(gain, 0.0)
    if not effects.offsets:
        zero = dict.fromkeys(zero, 0.0)
    params = truth.parameter_set()
    runs = []
    for speed in speeds_rpm:
        for load in loads_lbf:
            sim = simulate_run(truth, speed, load)
            t = sample_times(truth.duration_s, truth.sample_rate_Hz, rng, jitter_std_s=1e-4,
                             jitter=effects.jitter)
            t = t[t <= truth.duration_s]
            x_m = np.interp(t, sim["time_s"], sim["position_m"])
            p_true = sim["pressure_rod_Pa"].to_numpy()
            if truth.pressure_sensor_lag_s > 0:
                p_true = first_order_lag(sim["time_s"].to_numpy(), p_true, truth.pressure_sensor_lag_s)
            p_pa = np.interp(t, sim["time_s"], p_true)
            pos_v = POSITION_V_AT_ZERO + zero["position"] + x_m * 1e3 / POSITION_MM_PER_V * (1 + gain["position"])
            pres_v = PRESSURE_V_AT_ZERO + zero["pressure"] + p_pa / PSI_PA / PRESSURE_PSI_PER_V * (1 + gain["pressure"])
            cols = {}
            for key, v in (("position", pos_v), ("pressure", pres_v)):
                spec = channels[key]
                drift = random_walk(t, spec.drift_std, rng)
                noise = coloured_noise(t, spec.noise_std, spec.noise_corr_s, rng)
                if effects.drift:
                    v = v + drift
                if effects.noise:
                    v = v + noise
                if effects.quantisation:
                    v = quantise(v, spec.quantum)
                cols[spec.column] = np.clip(v, 0.0, 10.0)
            name = run_name(speed, load)
            runs.append(BenchRun(
                name=name,
                meta={"file": f"{name}.csv", "speed_command_rpm": int(speed), "load_lbf": int(load),
                      "command_start_s": truth.command_start_s},
                columns={"time_s": t, **cols},
                decimals={"time_s": 5, **{channels[k].column: channels[k].decimals for k in channels}},
            ))
    metadata: dict[str, Any] = {
        "description": "Lift tests of the HAFO transmission on the project's virtual test bench "
                       "(hafo_id.bench.lift_test): retraction against a hanging weight, "
                       "potentiometer and rod-pressure voltages at 100 Hz. Emulated, not measured.",
        "date": "2012-07-02",
        "source": f"hafo-id virtual test bench, seed {seed}; truth in tests/truth/{dataset_id}.json",
    }
    if characterization:
        metadata["characterization"] = dict(characterization)
    g = params
    metadata.update({
        "motor": {"model": "maxon EC 45 flat 50 W, 370426", "supply_voltage_V": float(g.supply_voltage_V)},
        "pump": {"model": "Takako TFH-040", "displacement_cc_rev": 0.40},
        "cylinder": {"model": "Bimba H-092-DUZ", "area_cap_m2": 0.000572, "area_rod_m2": 0.000496,
                     "stroke_mm": round(truth.stroke_m * 1e3, 3), "piston_mass_kg": 0.06},
        "dead_volume_mL": {"cap": 100, "rod": 100},
        "pipe": {"inner_diameter_mm": round(g.pipe_diameter_m * 1e3, 4), "length_m": round(g.pipe_length_m, 4)},
        "check_valve": {"cap_cracking_psi": 125, "rod_cracking_psi": 1},
        "fluid": {"name": "mineral oil", "density_kg_m3": 870, "viscosity_cSt": 40,
                  "bulk_modulus_Pa": 1.8e9},
        "calibration": {
            "position": {"volts_at_zero": POSITION_V_AT_ZERO, "mm_per_volt": POSITION_MM_PER_V},
            "pressure": {"volts_at_zero": PRESSURE_V_AT_ZERO, "psi_per_volt": PRESSURE_PSI_PER_V},
        },
        "sample_rate_Hz": truth.sample_rate_Hz,
    })
    truth_doc = {
        "dataset": dataset_id,
        "kind": "lift_test",
        "seed": seed,
        "generator": "hafo_id.bench.lift_test",
        "mechanisms": dict(truth.mechanisms),
        "parameters": {k: {"value": float(v)} for k, v in sorted(truth.parameters.items())},
        "effects": {k: dict(v) for k, v in truth.effects.items()},
        "effects_by_load_lbf": {str(k): v for k, v in truth.effects_by_load.items()},
        "instruments": {
            "position": {"gain_error": gain["position"], "zero_offset_V": zero["position"],
                         **channels["position"].__dict__},
            "pressure": {"gain_error": gain["pressure"], "zero_offset_V": zero["pressure"],
                         **channels["pressure"].__dict__},
        },
        "protocol": {"speeds_rpm": list(speeds_rpm), "loads_lbf": list(loads_lbf),
                     "duration_s": truth.duration_s, "command_start_s": truth.command_start_s,
                     "stroke_m": truth.stroke_m, "pressure_sensor_lag_s": truth.pressure_sensor_lag_s},
    }
    return BenchRecord(id=dataset_id, kind="lift_test", metadata=metadata, runs=runs, truth=truth_doc)


def load_N(load_lbf: float) -> float:
    return load_lbf * LBF_N


def speed_rad_s(speed_rpm: float) -> float:
    return speed_rpm * RPM_RAD_S


#: The truth of the bundled lift-test dataset (see docs/bench.md).  Chosen so that
#: the thesis's own analysis of its records gives Table 2.4 (per speed within 15 %)
#: and the §4.3 mismatch (light loads reach their steady rod pressure later).
REFERENCE_LIFT_TRUTH = LiftTruth(
    parameters={
        **BENCH_PUMP,
        # the rig's pump-to-rod tubing; Table 2.3's 2 m is the model's total. With 2 m
        # of 2.4 mm line the laminar drop at 2000 rpm (1.1 MPa) would ask 6 A of a
        # drive limited to 3.8 A, and the prototype could not have lifted 105 lbf.
        "pipe_length_m": 0.3,
        # no sharp-edged orifice across the piston: the leakage is the seal's film
        "cylinder_leak_area_m2": 1e-10,
    },
    effects={
        "speed_dependent_seal_leakage": {"coefficient_m3_s_Pa_per_m_s": 3e-10},
        "seal_friction": {"F_coulomb_N": 15.0},
        "motor_torque_limit": {"current_limit_A": 3.8},
        "entrained_air": {"alpha": 0.002},
    },
    effects_by_load={
        55: {"entrained_air": {"alpha": 0.003}},
        80: {"entrained_air": {"alpha": 0.002}},
        105: {"entrained_air": {"alpha": 0.0012}},
    },
    mechanisms={
        "speed_dependent_seal_leakage":
            "Cross-piston leakage through the piston seal's hydrodynamic film, whose "
            "conductance grows with sliding speed (k_v = 3e-10 m3/(s Pa) per m/s): the "
            "thesis's 'leakage orifice area dependent on pressure and piston speed' "
            "(Table 2.4 grows with speed; per speed it grows with load).",
        "seal_friction": "Coulomb friction of piston and rod seals, 15 N.",
        "motor_torque_limit": "The drive's current limit, 3.8 A (datasheet maximum; the same "
                              "drive as on the dynamometer bench), active in the start transient.",
        "entrained_air":
            "Air entrained in the closed circuit's oil (eq. 2.22), worked out of the oil as the "
            "session went on: the loads were run in increasing order, so the light-load runs "
            "saw the most gas (alpha 0.3 %, 0.2 %, 0.12 % at 55, 80, 105 lbf). Lighter loads "
            "therefore reach their steady rod pressure later, the opposite of the nominal "
            "model (§4.3). One gas content for all runs cannot reproduce it; the registry's "
            "entrained_air_by_load (a gas content trending exponentially with the run's load) "
            "can, approximately: the truth's steps by load are not exactly its trend.",
        "pipe": "0.3 m of 2.4 mm tubing between pump and rod port (declared in dataset.yaml).",
    },
)
