"""The named SI parameters of the lift-test model: unit, physical bounds, meaning.

This table is the single definition of what a parameter set contains; the
prototype values and their sources live in ``prototype.yaml``.  Its entries are
:class:`~hafo_id.parameters.vocabulary.Parameter` (the one vocabulary of the
prototype set, the effects and the fits); the parameters the transient fit varies
by default carry their fit :class:`~hafo_id.parameters.vocabulary.Hint`
(``hafo_id.identify.transient.BASELINE_FREE``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hafo_id.parameters.vocabulary import INF, Hint, Parameter


def _p(name, unit, description, lower=0.0, upper=INF, lower_inclusive=False, hint=None):
    return Parameter(name, unit, description, lower=lower, upper=upper, lower_inclusive=lower_inclusive,
                     hint=hint)


SPECS: tuple[Parameter, ...] = (
    # supply
    _p("supply_voltage_V", "V", "battery voltage (ideal source)"),
    # motor
    _p("motor_resistance_ohm", "ohm", "terminal resistance R, eq. (2.11)"),
    _p("motor_inductance_H", "H", "terminal inductance L, eq. (2.11)"),
    _p("motor_inertia_kg_m2", "kg m2", "rotor inertia J, eq. (2.12)"),
    _p("motor_torque_constant_Nm_A", "Nm/A", "torque constant K_t, eq. (2.12)"),
    _p("motor_speed_constant_rad_s_V", "rad/s/V", "speed constant K_N = 1/K_b, eq. (2.11)"),
    _p("motor_friction_torque_Nm", "Nm", "Coulomb drag T_friction, eq. (2.12)", lower_inclusive=True),
    _p("motor_friction_speed_scale_rad_s", "rad/s", "tanh regularisation speed of the drag"),
    _p("motor_friction_viscous_Nm_s_rad", "Nm s/rad", "viscous drag b_m of the motor (motor stage; 0 in eq. 2.12)",
       lower_inclusive=True),
    _p("motor_setpoint_scale_rad_s_V", "rad/s/V", "drive's set-value input scale (informational)"),
    # controller
    _p("controller_kp_V_s_rad", "V s/rad", "PI proportional gain K_P", lower_inclusive=True,
       hint=Hint(0.09, 0.005, 5.0)),
    _p("controller_ki_V_rad", "V/rad", "PI integral gain K_I", lower_inclusive=True,
       hint=Hint(0.75, 0.02, 50.0)),
    _p("controller_antiwindup_gain_1_s", "1/s", "back-calculation anti-windup gain K_aw", lower_inclusive=True),
    # the drive's architecture, where the thesis is silent (components/motor.py)
    _p("drive_current_mode", "1", "1: the speed PI commands a clamped current an inner loop tracks (a servo "
       "amplifier's cascade); 0: the thesis's PI commanding the voltage (eqs 2.11-2.12)", 0.0, 1.0, True),
    _p("controller_kp_A_s_rad", "A s/rad", "cascaded drive's PI proportional gain (drive_current_mode 1)",
       lower_inclusive=True, hint=Hint(0.159, 0.002, 20.0)),
    _p("controller_ki_A_rad", "A/rad", "cascaded drive's PI integral gain (drive_current_mode 1)",
       lower_inclusive=True, hint=Hint(1.32, 0.02, 200.0)),
    _p("controller_saturation_smoothing_V", "V", "width of the C1 corners of the voltage saturation"),
    # pump
    _p("pump_displacement_m3_rad", "m3/rad", "displacement D_p, eq. (2.13)"),
    _p("pump_volumetric_efficiency", "1", "eta_vol at nominal speed and pressure, eq. (2.15)", 0.0, 1.0, False),
    _p("pump_total_efficiency", "1", "eta_total; eta_mech = eta_total/eta_vol, eq. (2.16)", 0.0, 1.0, False),
    _p("pump_nominal_speed_rad_s", "rad/s", "omega_nom, eq. (2.15)"),
    _p("pump_nominal_pressure_Pa", "Pa", "p_nom, eq. (2.15)"),
    _p("pump_nominal_viscosity_m2_s", "m2/s", "nu_nom, eq. (2.15)"),
    _p("pump_torque_coulomb_Nm", "Nm", "the pump's Coulomb drag T_c (pump stage; 0 in eq. 2.16)",
       lower_inclusive=True),
    _p("pump_torque_viscous_Nm_s_rad", "Nm s/rad", "the pump's viscous drag b_p at nu_nom (pump stage; 0 in eq. 2.16)",
       lower_inclusive=True),
    _p("pump_pressure_friction_stribeck", "1", "low-speed rise f_s of the pump's pressure friction (0 in eq. 2.16)",
       lower_inclusive=True),
    _p("pump_friction_stribeck_speed_rad_s", "rad/s", "speed w_s over which the low-speed pressure friction decays"),
    # pipe
    _p("pipe_diameter_m", "m", "inner diameter D, eq. (2.17)"),
    _p("pipe_length_m", "m", "length L, eq. (2.17)", lower_inclusive=True),
    _p("pipe_reynolds_laminar", "1", "upper end of the laminar friction law"),
    _p("pipe_reynolds_turbulent", "1", "lower end of the turbulent (Blasius) friction law"),
    # valves
    _p("valve_discharge_coefficient", "1", "C_d of the check valves", 0.0, 1.0, False),
    _p("orifice_transition_pressure_Pa", "Pa", "regularisation pressure of sqrt(dp) laws"),
    _p("valve_smoothing", "1", "C1 corner width of the valve opening, fraction of the range"),
    _p("check_valve_cap_cracking_Pa", "Pa", "cracking pressure of the cap-side relief valve", lower_inclusive=True),
    _p("check_valve_cap_range_Pa", "Pa", "pressure rise from cracking to full opening"),
    _p("check_valve_cap_area_max_m2", "m2", "fully open flow area"),
    _p("check_valve_cap_area_leak_m2", "m2", "leakage area when closed", lower_inclusive=True),
    _p("check_valve_rod_cracking_Pa", "Pa", "cracking pressure of the make-up valve", lower_inclusive=True),
    _p("check_valve_rod_range_Pa", "Pa", "pressure rise from cracking to full opening"),
    _p("check_valve_rod_area_max_m2", "m2", "fully open flow area"),
    _p("check_valve_rod_area_leak_m2", "m2", "leakage area when closed", lower_inclusive=True),
    _p("tank_pressure_Pa", "Pa", "reservoir gauge pressure", -INF, INF, True),
    _p("tank_connection_area_m2", "m2", "open area cap side-tank in the 'tank' configuration (Fig 3.9)"),
    # cylinder
    _p("cylinder_area_cap_m2", "m2", "cap-side piston area A_C"),
    _p("cylinder_area_rod_m2", "m2", "rod-side (annulus) area A_R"),
    _p("cylinder_dead_volume_cap_m3", "m3", "cap-side dead volume V_0 (with hoses, pump), eq. (2.20)"),
    _p("cylinder_dead_volume_rod_m3", "m3", "rod-side dead volume V_0, eq. (2.20)"),
    _p("cylinder_stroke_m", "m", "stroke length"),
    _p("piston_mass_kg", "kg", "mass of piston and rod M, eq. (2.9)"),
    _p("cylinder_damping_N_s_m", "N s/m", "piston damping D, eq. (2.9)", lower_inclusive=True),
    _p("cylinder_leak_area_m2", "m2", "cross-piston leakage orifice area A, eq. (2.21)", lower_inclusive=True,
       hint=Hint(1e-7, 1e-10, 2e-6)),
    _p("cylinder_leak_discharge_coefficient", "1", "C_d of the leakage orifice, eq. (2.24)", 0.0, 1.0, False),
    _p("end_stop_stiffness_N_m", "N/m", "end-stop contact stiffness"),
    _p("end_stop_damping_N_s_m", "N s/m", "end-stop contact damping", lower_inclusive=True),
    _p("end_stop_smoothing_m", "m", "C1 contact transition length"),
    # fluid
    _p("fluid_density_kg_m3", "kg/m3", "density rho"),
    _p("fluid_viscosity_m2_s", "m2/s", "kinematic viscosity nu"),
    _p("fluid_bulk_modulus_Pa", "Pa", "liquid bulk modulus E_l, eq. (2.22)", hint=Hint(1.0e9, 5e7, 2.5e9)),
    _p("atmospheric_pressure_Pa", "Pa", "p_a, eq. (2.22)"),
    _p("gravity_m_s2", "m/s2", "standard gravity (load mass from load weight)"),
)

SPEC_BY_NAME: dict[str, Parameter] = {s.name: s for s in SPECS}
NAMES: tuple[str, ...] = tuple(s.name for s in SPECS)


def check_value(name: str, value: float) -> None:
    """Raise ValueError with a clear message when ``value`` is non-physical for ``name``."""
    spec = SPEC_BY_NAME[name]
    v = float(value)
    if v != v:
        raise ValueError(f"parameter {name} is NaN")
    if not spec.contains(v):
        rel = ">=" if spec.lower_inclusive else ">"
        hi = f" and <= {spec.upper:g}" if spec.upper != INF else ""
        raise ValueError(
            f"non-physical parameter {name} = {v!r} [{spec.unit}]: {spec.description} "
            f"must be {rel} {spec.lower:g}{hi}")


# ------------------------------------------------------------ estimates near a bound
def spec_like(name: str, like: str, unit: str | None = None, description: str | None = None) -> Parameter:
    """The physical range of the parameter ``like`` for a quantity of another name.

    For a stage's estimate that is not itself a parameter of the model but is bounded
    like one (any efficiency like ``pump_total_efficiency``; a leakage coefficient,
    never negative, like ``cylinder_leak_area_m2``), so that there is one vocabulary
    of physical ranges.
    """
    base = SPEC_BY_NAME[like]
    return Parameter(name, unit or base.unit, description or f"bounded like {like}",
                     lower=base.lower, upper=base.upper, lower_inclusive=base.lower_inclusive)


@dataclass(frozen=True)
class Clip:
    """An estimate judged against its physical range (see :func:`clip_to_range`)."""

    raw_value: float
    #: the value to use: the raw value, or the bound it was clipped to
    value: float
    clipped: bool
    #: distance outside the range (0 inside)
    excess: float
    #: what noise can produce: max(3 stderr, allowance)
    tolerance: float
    #: inside the range, or outside by no more than the tolerance and clipped
    explained: bool
    #: why not explained (empty when explained)
    reason: str = ""


def clip_to_range(spec: Parameter | str, value: float, stderr: float | None = None,
                  allowance: float = 0.0) -> Clip:
    """Judge an estimate against its physical range and clip it when noise explains it.

    The rule: an estimate outside the range of ``spec`` by no more than
    ``max(3 stderr, allowance)`` -- its own stated uncertainty, or ``allowance``, how
    far the instruments' calibration accuracy can move it (absolute, in the
    estimate's unit) -- is clipped to the bound it crossed.  Farther out, or NaN, or
    below an exclusive lower bound (no value on the bound may be used: a resistance
    must be > 0), it is not explained; the caller raises with its own context.
    """
    spec = SPEC_BY_NAME[spec] if isinstance(spec, str) else spec
    v = float(value)
    tol = max(3.0 * float(stderr) if stderr is not None and math.isfinite(stderr) else 0.0,
              float(allowance or 0.0))
    if not math.isfinite(v):
        return Clip(v, v, False, INF, tol, False, "it is not a finite number")
    if v > spec.upper:
        excess = v - spec.upper
        ok = excess <= tol
        return Clip(v, spec.upper if ok else v, ok, excess, tol, ok,
                    "" if ok else "more than noise can produce")
    below = v < spec.lower or (v == spec.lower and not spec.lower_inclusive)
    if below:
        excess = spec.lower - v
        if not spec.lower_inclusive:
            return Clip(v, v, False, excess, tol, False,
                        f"it must be > {spec.lower:g}, so no value on the bound can be used"
                        + (" (the data do not determine it)" if excess <= tol else ""))
        ok = excess <= tol
        return Clip(v, spec.lower if ok else v, ok, excess, tol, ok,
                    "" if ok else "more than noise can produce")
    return Clip(v, v, False, 0.0, tol, True)


def clip_message(name: str, spec: Parameter | str, c: Clip, stderr: float | None = None,
                 allowance_note: str = "") -> str:
    """The flag of a clipped estimate (names the parameter, raw value, bound, tolerance)."""
    spec = SPEC_BY_NAME[spec] if isinstance(spec, str) else spec
    pm = f" ± {stderr:.2g}" if stderr is not None else " (no stderr)"
    side = "exceeds" if c.raw_value > c.value else "is below"
    why = f"max(3 σ, {allowance_note})" if allowance_note else "3 σ"
    return (f"parameter {name} clipped to its physical range {spec.range_text()}: raw "
            f"{c.raw_value:.6g}{pm} {side} {c.value:g} by {c.excess:.2g}; used {c.value:g} "
            f"(within what noise can produce: {why} = {c.tolerance:.2g})")


def outside_message(name: str, spec: Parameter | str, c: Clip, stderr: float | None = None,
                    allowance_note: str = "") -> str:
    """Why an estimate outside its physical range is not explained by noise."""
    spec = SPEC_BY_NAME[spec] if isinstance(spec, str) else spec
    pm = f" ± {stderr:.2g}" if stderr is not None else " (no stderr)"
    why = f"max(3 σ, {allowance_note})" if allowance_note else "3 σ"
    return (f"{name} = {c.raw_value:.6g}{pm} [{spec.unit}] is outside its physical range "
            f"{spec.range_text()} by {c.excess:.3g}: {c.reason} ({why} = {c.tolerance:.2g})")
