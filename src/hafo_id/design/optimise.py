"""Design optimisation of the transmission (beyond the thesis, cf. its §5.1).

The thesis's inverse method (``hafo_id.design.inverse``, eqs 2.1-2.8) compares
one parameter at a time with constant efficiencies and "did not allow
optimization over a range of variables simultaneously" (§5.1).  Here six design
variables are searched together:

=========================  ===========================================  =========
variable                   meaning                                      unit
=========================  ===========================================  =========
``moment_arm_m``           moment arm at the ankle ``r``                m
``bore_diameter_m``        cylinder bore ``d`` (rod = ``ROD_TO_BORE d``) m
``displacement_m3_rev``    pump displacement ``D``                      m^3/rev
``motor_max_speed_rpm``    no-load speed of the motor winding at the    rpm
                           supply voltage (sets ``K = U_s / w_max``);
                           also the pump's speed rating
``motor_max_torque_Nm``    peak torque rating of the motor (sets its    N m
                           size: resistance, inertia, drag, mass)
``cracking_pressure_Pa``   cap-side check valve cracking pressure       Pa
=========================  ===========================================  =========

**Quasi-static model** (``evaluate``), one gait sample at a time; the ankle
demand ``T1, w1`` is the inverse method's (eqs 2.1-2.2, plantarflexion positive)
and plantarflexion is driven by *retracting* the piston (rod side, §2.5):

* piston ``F = T1 / r``, ``v = r w1`` (eqs 2.1, 2.2);
* chambers at steady state (eq 2.18, ``F = A_R p_R - A_C p_C``): while
  retracting the cap side expels more oil than the pump takes, the excess leaves
  through the cap-side check valve, so ``p_C = p_crack`` and ``p_R = (F + p_crack
  A_C) / A_R``; the cylinder force efficiency (eq 2.25) is then
  ``eta_p = F / (p_R A_R) = F / (F + p_crack A_C)``.  While extending, the
  make-up side is at tank pressure: ``p_C = -F / A_C`` (cap loaded) or ``p_R =
  F / A_R`` (rod loaded, back-driven).  Seal friction and cross-piston leakage
  are not included (``eta_f1 = eta_v1 = 1``);
* pump between the chambers, signed towards the rod side: ``Q = A_R v`` when
  retracting, ``A_C v`` when extending; pressure rise ``dp = p_R - p_C``.
  Shaft speed from eq 2.13 with the Hagen-Poiseuille leakage of eqs 2.14-2.15
  (``k_leak`` proportional to ``D``, calibrated on the TFH-040's 99 % at
  2000 rpm / 2000 psi, §3.3.1): ``w = (Q + k_leak dp) / D_rad``.  Shaft torque,
  a Wilson-type (Coulomb + viscous) model: ``T = D_rad (dp + C_f |dp| sgn w +
  k_visc w)``, i.e. ``eta_mech = 1 / (1 + C_f + k_visc w / dp)`` when pumping,
  calibrated so that ``eta_mech`` = 0.76 at 2000 rpm / 2000 psi and 0.62 at
  2000 rpm / 500 psi (the thesis's measured 62-76 %, §3.3.1; which test point
  gave which end is my assumption).  Back-driven (pump as motor) the same terms
  *reduce* the shaft torque: the loss model never creates energy;
* motor (eqs 2.11-2.12 at quasi-steady state plus rotor inertia): ``T_m = T +
  T_drag sgn w + J dw/dt``; ``i = T_m / K``; ``U = K w + R i``; battery power
  ``max(U i, 0) / eta_drive`` (no regeneration credited; drive losses via
  ``eta_drive``).  Copper loss ``i^2 R`` is in ``U i``.

**Motor scaling** (geometric similarity at fixed peak current density, from
the maxon EC 45 flat 370426 datasheet: 154 mN m peak, 260 g, 193 g cm^2,
``k_m = K_t / sqrt(R)`` = 35.7 mN m/A / sqrt(0.567 ohm), drag 6.85 mN m):
with the length ratio ``l = (T_max / 0.154)^(1/4)`` (torque ~ l^4), mass ~ l^3,
``k_m`` ~ l^(5/2) (``k_m^2 = T^2 / P_cu`` ~ l^5), inertia ~ l^5, drag ~ l^4.  The
winding is chosen for the speed: ``K = U_s / w_max``, ``R = K^2 / k_m^2``.

**Mass proxy** (second objective, kg): motor (above) + pump (power law fitted to
the Takako TFH series, App. C: 0.40/0.80/1.62/3.14 cc/rev, 0.27/0.43/0.96/1.94 kg)
+ cylinder (Bimba "500" series, App. C: base weight and weight per inch of
stroke for the 1-1/16 in H-09-DBZ and 1-1/2 in H-17-DBZ, power laws in the
bore) with stroke ``r * (ankle angle range of the gait)``.  The cylinder fit is
for 500-psi cylinders: a higher rating adds wall mass by a factor common to
every design of the same rating, so it is left out (a size proxy, not a bill
of materials).

**Constraints** (``g <= 0`` feasible, each normalised by its limit): peak motor
torque <= ``T_max``; ``|U| <= U_s``; ``|w| <= w_max``; peak chamber pressure <=
the pressure rating; and the cracking pressure must be at least the cap pressure
needed to extend under a dorsiflexor load (otherwise the cap relief valve opens
during dorsiflexion - the thesis's "must allow the cap-side pressure to reach a
value that causes extension", §3.5).  Meeting them at every sample of the cycle
meets the gait's peak torque *and* velocity.

**Objectives**: cycle-average battery power (W, the battery's energy per stride
divided by the stride time - what sizes the battery) and the mass proxy (kg).
The peak battery power is reported as well.

**Search**: a Latin-hypercube sample of the design box (``scipy.stats.qmc``),
feasibility filter, non-dominated sort, then an epsilon-constraint refinement
(``scipy.optimize.differential_evolution`` minimising power at mass levels
spanning the front) and a final non-dominated sort of everything found.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd

from hafo_id.components.pump import (
    hagen_poiseuille_coefficient,
    leakage_coefficient_m3_s_Pa,
    pump_speed_for_flow_rad_s,
    pump_torque_coulomb_viscous_Nm,
)
from hafo_id.design.inverse import piston_force_velocity
from hafo_id.io.units import INCH_M, LB_KG, PSI_PA, RPM_RAD_S
from hafo_id.parameters import load_parameters, load_ratings

#: the prototype's parameters (``parameters/prototype.yaml``, Table 2.3) and its
#: datasheet ratings (Appendix C): the reference of the scaling and loss models.
_PROTOTYPE_PARAMETERS = load_parameters("prototype")
_PROTOTYPE_RATINGS = load_ratings()

#: design variables, in the order of a design vector.
VARIABLES: tuple[str, ...] = (
    "moment_arm_m",
    "bore_diameter_m",
    "displacement_m3_rev",
    "motor_max_speed_rpm",
    "motor_max_torque_Nm",
    "cracking_pressure_Pa",
)

#: rod/bore diameter ratio of the prototype (Table 2.3: A_C 5.72 cm^2, A_R 4.96 cm^2).
ROD_TO_BORE = math.sqrt(
    1.0 - _PROTOTYPE_PARAMETERS.cylinder_area_rod_m2 / _PROTOTYPE_PARAMETERS.cylinder_area_cap_m2
)

#: constraint names (columns ``g_<name>``), each ``<= 0`` when met.
CONSTRAINTS: tuple[str, ...] = ("torque", "voltage", "speed", "pressure", "cracking")


@dataclass(frozen=True)
class Limits:
    """Limits that are not design variables (SI)."""

    pressure_rating_Pa: float = 2000.0 * PSI_PA  # §4.5: "withstand 2,000 psi"
    supply_voltage_V: float = _PROTOTYPE_RATINGS["motor_nominal_voltage_V"]  # EC 45 flat (App. C)
    drive_efficiency: float = 1.0  # motor drive losses (not modelled by default)
    rod_to_bore: float = ROD_TO_BORE


@dataclass(frozen=True)
class LossModel:
    """Component loss and scaling parameters (defaults: prototype data, see module doc)."""

    # the prototype's pump and motor (parameters/prototype.yaml: §3.3.1, Table 2.3, App. C)
    pump_volumetric_efficiency_nom: float = _PROTOTYPE_PARAMETERS.pump_volumetric_efficiency
    pump_nominal_speed_rpm: float = _PROTOTYPE_PARAMETERS.pump_nominal_speed_rad_s / RPM_RAD_S
    pump_nominal_pressure_Pa: float = _PROTOTYPE_PARAMETERS.pump_nominal_pressure_Pa
    pump_coulomb_fraction: float = 0.2171  # C_f, from eta_mech 0.76 / 0.62 (module doc)
    pump_viscous_ratio_nom: float = 0.0990  # k_visc w_nom / p_nom
    motor_ref_torque_Nm: float = _PROTOTYPE_RATINGS["motor_max_torque_Nm"]
    motor_ref_mass_kg: float = _PROTOTYPE_RATINGS["motor_mass_kg"]
    motor_ref_km_Nm_sqrtW: float = _PROTOTYPE_PARAMETERS.motor_torque_constant_Nm_A / math.sqrt(
        _PROTOTYPE_PARAMETERS.motor_resistance_ohm
    )  # K_t / sqrt(R)
    motor_ref_inertia_kg_m2: float = _PROTOTYPE_PARAMETERS.motor_inertia_kg_m2
    motor_ref_drag_Nm: float = _PROTOTYPE_PARAMETERS.motor_friction_torque_Nm  # I_0 K_t
    include_inertia: bool = False  # quasi-static like the thesis; see docs
    include_drag: bool = True

    @property
    def pump_viscous_coefficient_Pa_s(self) -> float:
        """``k_visc`` (Pa s/rad): viscous pump torque per displacement per unit speed."""
        return (
            self.pump_viscous_ratio_nom
            * self.pump_nominal_pressure_Pa
            / (self.pump_nominal_speed_rpm * RPM_RAD_S)
        )


#: Takako TFH series (App. C): displacement cc/rev -> mass kg.
TAKAKO_SERIES = ((0.40, 0.27), (0.80, 0.43), (1.62, 0.96), (3.14, 1.94))
#: Bimba "500" DBZ (App. C): bore in -> (base lb, lb per inch of stroke).
BIMBA_SERIES = ((1.0625, 0.57, 0.06), (1.5, 1.00, 0.10))


def _power_law(xs, ys) -> tuple[float, float]:
    """Least-squares ``y = a x^b`` in log-log; returns (a, b)."""
    b, loga = np.polyfit(np.log(xs), np.log(ys), 1)
    return float(math.exp(loga)), float(b)


_PUMP_FIT = _power_law([p[0] for p in TAKAKO_SERIES], [p[1] for p in TAKAKO_SERIES])
_CYL_BASE_FIT = _power_law([p[0] for p in BIMBA_SERIES], [p[1] for p in BIMBA_SERIES])
_CYL_STROKE_FIT = _power_law([p[0] for p in BIMBA_SERIES], [p[2] for p in BIMBA_SERIES])


def pump_mass_kg(displacement_m3_rev):
    """Pump mass from the Takako TFH power law (``a D^b``, D in cc/rev)."""
    a, b = _PUMP_FIT
    return a * (np.asarray(displacement_m3_rev) * 1e6) ** b


def cylinder_mass_kg(bore_diameter_m, stroke_m):
    """Cylinder mass from the Bimba "500" power laws: base(d) + per-inch(d) * stroke."""
    d_in = np.asarray(bore_diameter_m) / INCH_M
    a0, b0 = _CYL_BASE_FIT
    a1, b1 = _CYL_STROKE_FIT
    return (a0 * d_in**b0 + a1 * d_in**b1 * np.asarray(stroke_m) / INCH_M) * LB_KG


def motor_scale(motor_max_torque_Nm, losses: LossModel = LossModel()) -> dict[str, np.ndarray]:
    """Geometric-similarity motor scaling: mass, k_m, inertia and drag from ``T_max``."""
    lam = (np.asarray(motor_max_torque_Nm, dtype=float) / losses.motor_ref_torque_Nm) ** 0.25
    return {
        "length_ratio": lam,
        "mass_kg": losses.motor_ref_mass_kg * lam**3,
        "km_Nm_sqrtW": losses.motor_ref_km_Nm_sqrtW * lam**2.5,
        "inertia_kg_m2": losses.motor_ref_inertia_kg_m2 * lam**5,
        "drag_Nm": losses.motor_ref_drag_Nm * lam**4,
    }


# -- gait demand --------------------------------------------------------------------


@dataclass(frozen=True)
class GaitDemand:
    """Ankle demand over one cycle, as arrays (plantarflexion positive, SI)."""

    torque_Nm: np.ndarray
    angular_velocity_rad_s: np.ndarray
    gait_percent: np.ndarray
    stride_time_s: float
    angle_range_rad: float
    label: str = "gait"

    @property
    def dt_s(self) -> float:
        return self.stride_time_s / len(self.torque_Nm)

    @property
    def peak_torque_Nm(self) -> float:
        return float(np.max(np.abs(self.torque_Nm)))

    @property
    def peak_velocity_rad_s(self) -> float:
        return float(np.max(np.abs(self.angular_velocity_rad_s)))


def demand_from_gait(frame: pd.DataFrame, stride_time_s: float | None = None, label="gait"):
    """``GaitDemand`` from the SI frame of an ingested ``gait`` run.

    The samples must be uniform over one cycle; the stride time comes from
    ``time_s`` (``n * dt``) unless given.
    """
    torque = frame["torque_Nm"].to_numpy(float)
    omega = frame["angular_velocity_rad_s"].to_numpy(float)
    n = len(torque)
    if stride_time_s is None:
        t = frame["time_s"].to_numpy(float)
        stride_time_s = float(np.median(np.diff(t)) * n)
    pct = (
        frame["gait_percent"].to_numpy(float)
        if "gait_percent" in frame.columns
        else np.arange(n) * 100.0 / n
    )
    angle = frame["angle_rad"].to_numpy(float) if "angle_rad" in frame.columns else None
    rng = float(np.ptp(angle)) if angle is not None else math.radians(30.0)
    return GaitDemand(torque, omega, pct, float(stride_time_s), rng, label)


# -- design vectors and spaces ------------------------------------------------------


@dataclass(frozen=True)
class Design:
    """One point of the design space (SI; rpm for the motor speed)."""

    moment_arm_m: float
    bore_diameter_m: float
    displacement_m3_rev: float
    motor_max_speed_rpm: float
    motor_max_torque_Nm: float
    cracking_pressure_Pa: float

    def vector(self) -> np.ndarray:
        return np.array([getattr(self, k) for k in VARIABLES], dtype=float)

    @classmethod
    def from_vector(cls, x: Sequence[float]) -> Design:
        return cls(**{k: float(v) for k, v in zip(VARIABLES, x, strict=True)})


#: the prototype (§2.3, Table 2.3): 14 cm, 1-1/16 in, 0.40 cc/rev, maxon 370426
#: (268 rpm/V at 24 V = 6432 rpm no-load, 154 mN m peak), 125 psi cap check valve.
PROTOTYPE = Design(0.14, 1.0625 * INCH_M, 0.40e-6, 268.0 * 24.0, 0.154, 125.0 * PSI_PA)
#: the §4.5 recommendation, with the thesis's 1.2 N m and the prototype's valve.
THESIS_RECOMMENDATION = Design(0.05, 0.5 * INCH_M, 0.40e-6, 6000.0, 1.2, 125.0 * PSI_PA)


@dataclass(frozen=True)
class DesignSpace:
    """Bounds (lower, upper) of each variable; equal bounds fix a variable."""

    moment_arm_m: tuple[float, float] = (0.02, 0.16)
    bore_diameter_m: tuple[float, float] = (0.25 * INCH_M, 1.5 * INCH_M)
    displacement_m3_rev: tuple[float, float] = (0.05e-6, 1.0e-6)
    motor_max_speed_rpm: tuple[float, float] = (2000.0, 20000.0)
    motor_max_torque_Nm: tuple[float, float] = (0.05, 3.0)
    cracking_pressure_Pa: tuple[float, float] = (3.0 * PSI_PA, 150.0 * PSI_PA)
    limits: Limits = field(default_factory=Limits)
    losses: LossModel = field(default_factory=LossModel)

    def bounds(self) -> np.ndarray:
        return np.array([getattr(self, k) for k in VARIABLES], dtype=float)

    def free(self) -> np.ndarray:
        b = self.bounds()
        return b[:, 1] > b[:, 0]

    def fix(self, **values: float) -> DesignSpace:
        """Copy with some variables fixed to one value."""
        return replace(self, **{k: (float(v), float(v)) for k, v in values.items()})


def thesis_constrained_space(**overrides) -> DesignSpace:
    """The thesis's §4.5 constraints: ½ in bore, 0.40 cc/rev, 6000 rpm, 2000 psi.

    Moment arm, motor torque rating and cracking pressure stay free.
    """
    space = DesignSpace(limits=Limits(pressure_rating_Pa=2000.0 * PSI_PA)).fix(
        bore_diameter_m=0.5 * INCH_M, displacement_m3_rev=0.40e-6, motor_max_speed_rpm=6000.0
    )
    return replace(space, **overrides) if overrides else space


# -- the model ------------------------------------------------------------------------


def _periodic_derivative(y: np.ndarray, dt: float) -> np.ndarray:
    """Central difference along the last axis of a periodic signal."""
    return (np.roll(y, -1, axis=-1) - np.roll(y, 1, axis=-1)) / (2.0 * dt)


def cylinder_pressures(force_N, velocity_m_s, area_cap_m2, area_rod_m2, cracking_Pa):
    """Steady-state chamber pressures (p_R, p_C) in Pa (see module doc; eq 2.18).

    Retracting (``v >= 0``): ``p_C = max(p_crack, -F/A_C)``, ``p_R = max(0, (F + p_C
    A_C)/A_R)``.  Extending: the unloaded side at tank pressure (0 gauge).
    """
    F = np.asarray(force_N, float)
    v = np.asarray(velocity_m_s, float)
    A_C, A_R, pc = (np.asarray(a, float) for a in (area_cap_m2, area_rod_m2, cracking_Pa))
    retract = v >= 0.0
    pc_ret = np.maximum(pc, -F / A_C)
    pr_ret = np.maximum(0.0, (F + pc_ret * A_C) / A_R)
    pr_ext = np.where(F > 0.0, F / A_R, 0.0)
    pc_ext = np.where(F > 0.0, 0.0, -F / A_C)
    return np.where(retract, pr_ret, pr_ext), np.where(retract, pc_ret, pc_ext)


def cylinder_force_efficiency(force_N, area_cap_m2, cracking_Pa):
    """Eq 2.25 at steady state while retracting: ``F / (p_R A_R) = F / (F + p_crack A_C)``."""
    F = np.asarray(force_N, float)
    return F / (F + np.asarray(cracking_Pa) * np.asarray(area_cap_m2))


def pump_leakage_coefficient(displacement_m3_rev, losses: LossModel = LossModel()):
    """``k_leak`` (m^3/(s Pa)) of eqs 2.14-2.15 (``components.pump``) for a pump of
    displacement ``D``, calibrated at its nominal point, with the oil at the nominal
    viscosity: ``k_leak = D_rad w_nom (1 - eta_vol) / p_nom``."""
    p = _PROTOTYPE_PARAMETERS
    nu, rho = p.pump_nominal_viscosity_m2_s, p.fluid_density_kg_m3
    k_hp_per_displacement = hagen_poiseuille_coefficient(
        1.0, losses.pump_nominal_speed_rpm * RPM_RAD_S, losses.pump_volumetric_efficiency_nom,
        nu, rho, losses.pump_nominal_pressure_Pa,
    )
    d_rad = np.asarray(displacement_m3_rev, float) / (2.0 * math.pi)
    return d_rad * leakage_coefficient_m3_s_Pa(k_hp_per_displacement, nu, rho)


def pump_shaft(flow_m3_s, dp_Pa, displacement_m3_rev, losses: LossModel = LossModel()):
    """Pump shaft speed (rad/s) and torque (N m) for a signed flow and pressure rise.

    ``w = (Q + k_leak dp) / D_rad`` (eq 2.13 with eqs 2.14-2.15,
    ``pump_leakage_coefficient``); ``T = D_rad (dp + C_f |dp| sgn w + k_visc w)``
    (``components.pump.pump_torque_coulomb_viscous_Nm``).
    """
    D_rad = np.asarray(displacement_m3_rev, float) / (2.0 * math.pi)
    k_leak = pump_leakage_coefficient(displacement_m3_rev, losses)
    w = pump_speed_for_flow_rad_s(flow_m3_s, dp_Pa, D_rad, k_leak)
    torque = pump_torque_coulomb_viscous_Nm(
        dp_Pa, w, D_rad, losses.pump_coulomb_fraction, losses.pump_viscous_coefficient_Pa_s
    )
    return w, torque


def pump_efficiencies(speed_rpm, dp_Pa, losses: LossModel = LossModel()):
    """Volumetric, mechanical and total pump efficiency when pumping (``pump_shaft``'s
    model): ``eta_vol = 1 - k_leak dp / (D_rad w)``, ``eta_mech = D_rad dp / T``."""
    w = np.asarray(speed_rpm, float) * RPM_RAD_S
    dp = np.asarray(dp_Pa, float)
    k_leak_per_rad = pump_leakage_coefficient(2.0 * math.pi, losses)  # per unit D_rad
    eta_v = 1.0 - k_leak_per_rad * dp / w
    torque_per_rad = pump_torque_coulomb_viscous_Nm(
        dp, w, 1.0, losses.pump_coulomb_fraction, losses.pump_viscous_coefficient_Pa_s
    )
    eta_m = dp / torque_per_rad
    return eta_v, eta_m, eta_v * eta_m


def evaluate(
    X,
    demand: GaitDemand,
    limits: Limits = Limits(),
    losses: LossModel = LossModel(),
    traces: bool = False,
) -> pd.DataFrame | dict[str, np.ndarray]:
    """Objectives, constraint margins and peak requirements of designs over the gait.

    ``X`` is an ``(n, 6)`` array of design vectors (``VARIABLES`` order), a
    ``Design``, or a sequence of them.  Returns a DataFrame with one row per
    design: the variables, ``avg_battery_power_W``, ``peak_battery_power_W``,
    ``mass_kg`` (and its parts), ``g_<constraint>`` (<= 0 met), ``feasible``,
    ``max_violation`` and the peak requirements.  With ``traces=True`` returns the
    per-sample arrays (``(n, m)``) instead.
    """
    if isinstance(X, Design):
        X = X.vector()[None, :]
    elif isinstance(X, Sequence) and X and isinstance(X[0], Design):
        X = np.array([d.vector() for d in X])
    X = np.atleast_2d(np.asarray(X, dtype=float))
    r, d, D, n_max, T_max, p_crack = (X[:, [k]] for k in range(6))

    A_C = math.pi * d**2 / 4.0
    A_R = A_C * (1.0 - limits.rod_to_bore**2)
    F, v = piston_force_velocity(demand.torque_Nm[None, :], demand.angular_velocity_rad_s[None, :], r)
    p_R, p_C = cylinder_pressures(F, v, A_C, A_R, p_crack)
    Q = np.where(v >= 0.0, A_R * v, A_C * v)
    dp = p_R - p_C
    w, T_pump = pump_shaft(Q, dp, D, losses)

    scale = motor_scale(T_max, losses)
    w_max = n_max * RPM_RAD_S
    K = limits.supply_voltage_V / w_max
    R = K**2 / scale["km_Nm_sqrtW"] ** 2
    T_m = T_pump.copy()
    if losses.include_drag:
        T_m = T_m + scale["drag_Nm"] * np.tanh(w / 1.0)
    if losses.include_inertia:
        T_m = T_m + scale["inertia_kg_m2"] * _periodic_derivative(w, demand.dt_s)
    i = T_m / K
    U = K * w + R * i
    P_el = U * i
    P_batt = np.maximum(P_el, 0.0) / limits.drive_efficiency

    if traces:
        return {
            "force_N": F, "velocity_m_s": v, "pressure_rod_Pa": p_R, "pressure_cap_Pa": p_C,
            "pump_flow_m3_s": Q, "pump_dp_Pa": dp, "motor_speed_rad_s": w,
            "pump_torque_Nm": T_pump, "motor_torque_Nm": T_m, "current_A": i, "voltage_V": U,
            "electrical_power_W": P_el, "battery_power_W": P_batt,
            "ankle_power_W": (demand.torque_Nm * demand.angular_velocity_rad_s)[None, :] + 0 * F,
        }

    ext_cap = (v < 0.0) & (F < 0.0)
    p_dorsi = np.max(np.where(ext_cap, -F / A_C, 0.0), axis=1, keepdims=True)
    g = {
        "torque": np.max(np.abs(T_m), axis=1, keepdims=True) / T_max - 1.0,
        "voltage": np.max(np.abs(U), axis=1, keepdims=True) / limits.supply_voltage_V - 1.0,
        "speed": np.max(np.abs(w), axis=1, keepdims=True) / w_max - 1.0,
        "pressure": np.max(np.maximum(p_R, p_C), axis=1, keepdims=True) / limits.pressure_rating_Pa
        - 1.0,
        "cracking": p_dorsi / p_crack - 1.0,
    }
    stroke = r * demand.angle_range_rad
    m_motor = scale["mass_kg"]
    m_pump = pump_mass_kg(D)
    m_cyl = cylinder_mass_kg(d, stroke)
    k_peak = np.argmax(F, axis=1)
    rows = np.arange(len(X))
    eta_p_peak = cylinder_force_efficiency(F[rows, k_peak], A_C[:, 0], p_crack[:, 0])
    ankle_w = float(np.mean(demand.torque_Nm * demand.angular_velocity_rad_s))
    out = {k: X[:, j] for j, k in enumerate(VARIABLES)}
    out.update(
        {
            "avg_battery_power_W": P_batt.mean(axis=1),
            "peak_battery_power_W": P_batt.max(axis=1),
            "avg_ankle_power_W": np.full(len(X), ankle_w),
            "mass_kg": (m_motor + m_pump + m_cyl)[:, 0],
            "motor_mass_kg": m_motor[:, 0],
            "pump_mass_kg": m_pump[:, 0],
            "cylinder_mass_kg": m_cyl[:, 0],
            "stroke_m": stroke[:, 0],
            "peak_pressure_Pa": np.max(np.maximum(p_R, p_C), axis=1),
            "peak_pressure_psi": np.max(np.maximum(p_R, p_C), axis=1) / PSI_PA,
            "peak_motor_torque_Nm": np.max(np.abs(T_m), axis=1),
            "peak_pump_torque_Nm": np.max(np.abs(T_pump), axis=1),
            "peak_motor_speed_rpm": np.max(np.abs(w), axis=1) / RPM_RAD_S,
            "peak_voltage_V": np.max(np.abs(U), axis=1),
            "peak_current_A": np.max(np.abs(i), axis=1),
            "peak_piston_velocity_m_s": np.max(np.abs(v), axis=1),
            "peak_piston_force_N": np.max(np.abs(F), axis=1),
            "dorsiflexion_cap_pressure_Pa": p_dorsi[:, 0],
            "cylinder_efficiency_at_peak_force": eta_p_peak,
            "torque_constant_Nm_A": K[:, 0],
            "resistance_ohm": R[:, 0],
        }
    )
    G = np.hstack([g[c] for c in CONSTRAINTS])
    for j, c in enumerate(CONSTRAINTS):
        out[f"g_{c}"] = G[:, j]
    out["max_violation"] = np.max(G, axis=1)
    out["feasible"] = out["max_violation"] <= 0.0
    return pd.DataFrame(out)


# -- search ---------------------------------------------------------------------------


def nondominated(F: np.ndarray) -> np.ndarray:
    """Mask of the non-dominated rows of ``F`` (minimise every column)."""
    F = np.asarray(F, float)
    n = len(F)
    mask = np.ones(n, dtype=bool)
    order = np.lexsort(F.T[::-1])  # by first objective, then the others
    best_rest = np.inf
    if F.shape[1] == 2:
        # sweep: sorted by f0 (ties by f1), a point is dominated iff an earlier one has f1 <= it
        prev = None
        for k in order:
            f = F[k]
            if prev is not None and np.all(prev == f):
                mask[k] = False  # duplicate
                continue
            if f[1] >= best_rest:
                mask[k] = False
            else:
                best_rest = f[1]
            prev = f
        return mask
    for a in range(n):
        if not mask[a]:
            continue
        dom = np.all(F <= F[a], axis=1) & np.any(F < F[a], axis=1)
        if dom.any():
            mask[a] = False
    return mask


def latin_hypercube(space: DesignSpace, n: int, seed: int = 0) -> np.ndarray:
    """``n`` Latin-hypercube design vectors in ``space`` (log-uniform in the positive
    scale variables displacement, torque and cracking pressure)."""
    from scipy.stats import qmc

    b = space.bounds()
    u = qmc.LatinHypercube(d=len(VARIABLES), seed=seed).random(n)
    return _from_unit(u, b)


_LOG_VARS = np.array([False, False, True, True, True, True])


def _from_unit(u: np.ndarray, b: np.ndarray) -> np.ndarray:
    lo, hi = b[:, 0], b[:, 1]
    lin = lo + u * (hi - lo)
    logv = np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo)))
    return np.where(_LOG_VARS, logv, lin)


OBJECTIVES = ("avg_battery_power_W", "mass_kg")


def _penalised(space: DesignSpace, demand: GaitDemand, mass_cap: float | None, objective: str):
    b = space.bounds()

    def f(U: np.ndarray) -> np.ndarray:  # U: (6, S) for the vectorised DE
        X = _from_unit(np.atleast_2d(U.T), b)
        res = evaluate(X, demand, space.limits, space.losses)
        viol = np.maximum(
            res[[f"g_{c}" for c in CONSTRAINTS]].to_numpy(), 0.0
        ).sum(axis=1)
        if mass_cap is not None:
            viol = viol + np.maximum(res["mass_kg"].to_numpy() / mass_cap - 1.0, 0.0)
        return res[objective].to_numpy() * (1.0 + 100.0 * viol) + 1e4 * viol

    return f


def minimise(
    space: DesignSpace,
    demand: GaitDemand,
    objective: str = "avg_battery_power_W",
    mass_cap_kg: float | None = None,
    seed: int = 0,
    maxiter: int = 300,
    popsize: int = 20,
    x0: np.ndarray | None = None,
) -> pd.Series:
    """Minimise one objective subject to the constraints (and ``mass <= mass_cap_kg``).

    ``scipy.optimize.differential_evolution`` on the unit cube of ``space`` with
    a penalty on the normalised constraint violation; returns the evaluated row
    (``feasible`` tells whether the optimum met every constraint).
    """
    from scipy.optimize import differential_evolution

    b = space.bounds()
    free = space.free()
    f = _penalised(space, demand, mass_cap_kg, objective)
    bounds = [(0.0, 1.0) if fr else (0.0, 0.0) for fr in free]
    init = "latinhypercube"
    if x0 is not None:
        from scipy.stats import qmc

        pop = qmc.LatinHypercube(d=6, seed=seed).random(popsize * int(free.sum()))
        u0 = _to_unit(np.atleast_2d(x0), b)
        pop[: len(u0)] = u0
        pop[:, ~free] = 0.0
        init = pop
    res = differential_evolution(
        f, bounds, seed=seed, maxiter=maxiter, popsize=popsize, tol=1e-8, polish=False,
        vectorized=True, updating="deferred", init=init,
    )
    X = _from_unit(res.x[None, :], b)
    return evaluate(X, demand, space.limits, space.losses).iloc[0]


def _to_unit(X: np.ndarray, b: np.ndarray) -> np.ndarray:
    lo, hi = b[:, 0], b[:, 1]
    span = np.where(hi > lo, hi - lo, 1.0)
    lspan = np.where(hi > lo, np.log(hi) - np.log(lo), 1.0)
    lin = (X - lo) / span
    logu = (np.log(X) - np.log(lo)) / lspan
    return np.clip(np.where(_LOG_VARS, logu, lin), 0.0, 1.0)


def pareto_front(
    space: DesignSpace,
    demand: GaitDemand,
    n_samples: int = 20000,
    n_levels: int = 8,
    seed: int = 0,
    maxiter: int = 150,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Feasible region and Pareto front of (average battery power, mass).

    Returns ``(sample, front)``: the evaluated Latin-hypercube sample (column
    ``source="lhs"``) and the non-dominated feasible designs of the sample plus
    the epsilon-constraint optima (``source="eps"``), sorted by mass.
    """
    X = latin_hypercube(space, n_samples, seed)
    sample = evaluate(X, demand, space.limits, space.losses)
    sample["source"] = "lhs"
    feas = sample[sample["feasible"]]
    found = [feas]
    if len(feas):
        nd = feas[nondominated(feas[list(OBJECTIVES)].to_numpy())]
        m_lo, m_hi = nd["mass_kg"].min(), nd["mass_kg"].max()
        levels = np.geomspace(m_lo, m_hi, n_levels) if m_hi > m_lo else [m_hi]
        rows = []
        for k, cap in enumerate(levels):
            start = nd[nd["mass_kg"] <= cap].sort_values("avg_battery_power_W").head(5)
            row = minimise(
                space, demand, mass_cap_kg=float(cap) * (1 + 1e-9), seed=seed + k,
                maxiter=maxiter, popsize=15, x0=start[list(VARIABLES)].to_numpy(),
            )
            rows.append(row)
        eps = pd.DataFrame(rows)
        eps["source"] = "eps"
        found.append(eps[eps["feasible"]])
    allf = pd.concat(found, ignore_index=True)
    front = allf[nondominated(allf[list(OBJECTIVES)].to_numpy())]
    return sample, front.sort_values("mass_kg").reset_index(drop=True)


def feasible_region_summary(sample: pd.DataFrame) -> dict[str, Any]:
    """Fraction feasible, which constraint binds most often, and the feasible ranges."""
    feas = sample[sample["feasible"]]
    G = sample[[f"g_{c}" for c in CONSTRAINTS]].to_numpy()
    out: dict[str, Any] = {
        "n_samples": int(len(sample)),
        "n_feasible": int(len(feas)),
        "feasible_fraction": float(len(feas) / max(len(sample), 1)),
        "violated_fraction": {c: float(np.mean(G[:, j] > 0)) for j, c in enumerate(CONSTRAINTS)},
    }
    if len(feas):
        out["feasible_range"] = {
            k: [float(feas[k].min()), float(feas[k].max())]
            for k in (*VARIABLES, *OBJECTIVES)
        }
    return out


# -- the thesis-constrained optimum and a sweep point -----------------------------------


def thesis_constrained_optimum(
    demand: GaitDemand, objective: str = "mass_kg", seed: int = 0, **kw
) -> pd.Series:
    """Optimum under the §4.5 constraints (``thesis_constrained_space``).

    ``objective="mass_kg"`` gives the lightest feasible design (the thesis's
    "lightweight and compact"); ``"avg_battery_power_W"`` the most frugal one.
    """
    return minimise(thesis_constrained_space(), demand, objective=objective, seed=seed, **kw)


def sweep_point(
    params: Mapping[str, float],
    demand: GaitDemand,
    moment_arms_m: Sequence[float],
    torque_ratings_Nm: Sequence[float],
    limits: Limits = Limits(),
    losses: LossModel = LossModel(),
) -> dict[str, Any]:
    """One sweep job: fixed bore, displacement, motor speed and cracking pressure.

    ``params`` holds ``bore_in``, ``displacement_cc_rev``, ``motor_speed_rpm`` and
    ``cracking_psi`` (the Paramspace columns).  Every (moment arm, torque rating)
    pair of the grids is evaluated; returns the counts, the feasible moment-arm
    interval, the minimum-power and minimum-mass feasible designs and the local
    non-dominated set, JSON-serialisable.
    """
    r = np.asarray(moment_arms_m, float)
    t = np.asarray(torque_ratings_Nm, float)
    R, T = np.meshgrid(r, t, indexing="ij")
    n = R.size
    X = np.column_stack(
        [
            R.ravel(),
            np.full(n, float(params["bore_in"]) * INCH_M),
            np.full(n, float(params["displacement_cc_rev"]) * 1e-6),
            np.full(n, float(params["motor_speed_rpm"])),
            T.ravel(),
            np.full(n, float(params["cracking_psi"]) * PSI_PA),
        ]
    )
    res = evaluate(X, demand, limits, losses)
    feas = res[res["feasible"]]
    out: dict[str, Any] = {
        "params": {k: float(v) for k, v in params.items()},
        "n_evaluated": int(n),
        "n_feasible": int(len(feas)),
        "limits": asdict(limits),
        "gait": demand.label,
    }
    if len(feas):
        nd = feas[nondominated(feas[list(OBJECTIVES)].to_numpy())].sort_values("mass_kg")
        out["feasible_moment_arm_m"] = [float(feas["moment_arm_m"].min()),
                                        float(feas["moment_arm_m"].max())]
        out["min_power"] = row_dict(feas.loc[feas["avg_battery_power_W"].idxmin()])
        out["min_mass"] = row_dict(feas.loc[feas["mass_kg"].idxmin()])
        out["nondominated"] = [row_dict(row) for _, row in nd.iterrows()]
    else:
        best = res.loc[res["max_violation"].idxmin()]
        out["least_infeasible"] = row_dict(best)
        out["nondominated"] = []
    return out


def row_dict(row: pd.Series) -> dict[str, Any]:
    """An evaluated design row as plain JSON values (bools, floats, strings)."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        if isinstance(v, np.bool_ | bool):
            out[k] = bool(v)
        elif isinstance(v, np.integer | np.floating | int | float):
            out[k] = float(v)
        else:
            out[k] = v
    return out


def sweep_table(points: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """Flatten sweep-point results: one row per locally non-dominated design (or one
    infeasible row per point), with the point's parameters first."""
    rows = []
    for p in points:
        base = {f"sweep_{k}": v for k, v in p["params"].items()}
        base["sweep_n_feasible"] = p["n_feasible"]
        base["sweep_n_evaluated"] = p["n_evaluated"]
        if p["nondominated"]:
            for d in p["nondominated"]:
                rows.append({**base, **d})
        else:
            rows.append({**base, **p["least_infeasible"]})
    return pd.DataFrame(rows)


def sweep_grid(grid: Mapping[str, Sequence[float]]) -> pd.DataFrame:
    """Full-factorial Paramspace frame from ``{column: values}``."""
    import itertools

    cols = list(grid)
    return pd.DataFrame(list(itertools.product(*(grid[c] for c in cols))), columns=cols)


def compare_with_recommendation(opt: pd.Series) -> dict[str, dict[str, float]]:
    """The optimum against the §4.5 numbers (5 cm, ½ in, 0.40 cc/rev, 6000 rpm,
    about 1.2 N m, about 2000 psi): value, thesis value and relative difference."""
    thesis = {
        "moment_arm_m": 0.05,
        "bore_diameter_m": 0.5 * INCH_M,
        "displacement_m3_rev": 0.40e-6,
        "motor_max_speed_rpm": 6000.0,
        "peak_motor_torque_Nm": 1.2,
        "peak_pressure_psi": 2000.0,
    }
    return {
        k: {"value": float(opt[k]), "thesis": v, "relative_difference": float(opt[k] / v - 1.0)}
        for k, v in thesis.items()
    }


__all__ = [
    "CONSTRAINTS",
    "OBJECTIVES",
    "PROTOTYPE",
    "THESIS_RECOMMENDATION",
    "VARIABLES",
    "Design",
    "DesignSpace",
    "GaitDemand",
    "Limits",
    "LossModel",
    "compare_with_recommendation",
    "cylinder_force_efficiency",
    "cylinder_mass_kg",
    "cylinder_pressures",
    "demand_from_gait",
    "evaluate",
    "feasible_region_summary",
    "latin_hypercube",
    "minimise",
    "motor_scale",
    "nondominated",
    "pareto_front",
    "pump_efficiencies",
    "pump_leakage_coefficient",
    "pump_mass_kg",
    "pump_shaft",
    "row_dict",
    "sweep_grid",
    "sweep_point",
    "sweep_table",
    "thesis_constrained_optimum",
    "thesis_constrained_space",
]
