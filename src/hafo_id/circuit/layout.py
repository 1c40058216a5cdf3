"""Layout of the flat float64 parameter vector, of the state vector and of the
derived signals.

The compiled right-hand side reads every model quantity from one float64 vector,
so any parameter, effect parameter or experiment setting can change between calls
without recompiling.  The vector is the thesis model's base slots (:data:`SLOTS`,
declared once in :data:`BASE_SLOTS`; ``P_<SLOT>`` is the index of a slot, generated
from that tuple) followed by one block per registered term effect, allocated from
the effect's declaration (:class:`ModelLayout`, :func:`model_layout`): its
parameters, its constants and its "on" slot.  ``A_<NAME>`` indexes the derived
signals :data:`AUX_NAMES` likewise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

# state vector
X_CURRENT = 0  # motor current i [A]
X_SPEED = 1  # motor speed w [rad/s]
X_INTEGRATOR = 2  # PI integral term z [V] (drive_current_mode 1: [A], the cascade's current)
X_PRESSURE_ROD = 3  # rod-side pressure p_R [Pa, gauge]
X_PRESSURE_CAP = 4  # cap-side pressure p_C [Pa, gauge]
X_POSITION = 5  # retraction stroke x [m]
X_VELOCITY = 6  # piston velocity v [m/s]
N_STATES = 7
STATE_NAMES = ("motor_current_A", "motor_speed_rad_s", "controller_integrator_V",
               "pressure_rod_Pa", "pressure_cap_Pa", "position_m", "velocity_m_s")

# cap-side configurations (the thesis's Figs 3.8, 3.9, 3.10)
CAP_CHECK_VALVE = 0
CAP_TANK = 1
CAP_BLOCKED = 2

# parameter vector: the thesis model's slots.  A name alone is set from the parameter
# set, the experiment or derived in packing.py; (name, value) is a slot an effect
# re-parameterises, with the value that is the thesis's (the effect off): no gas
# (eq. 2.22 gives E_l), no current limit, no pump speed loss.
BASE_SLOTS = (
    "supply_voltage_V",
    "motor_resistance_ohm",
    "motor_inductance_H",
    "motor_inertia_kg_m2",
    "motor_torque_constant_Nm_A",
    "motor_back_emf_constant_V_s_rad",
    "motor_friction_torque_Nm",
    "motor_friction_speed_scale_rad_s",
    "motor_friction_viscous_Nm_s_rad",
    "controller_kp_V_s_rad",
    "controller_ki_V_rad",
    "controller_antiwindup_gain_1_s",
    "controller_saturation_smoothing_V",
    "drive_current_mode",
    "controller_kp_A_s_rad",
    "controller_ki_A_rad",
    ("current_limit_on", 0.0),
    ("current_limit_A", 1e9),
    ("current_limit_gain_V_A", 0.0),
    ("current_limit_smoothing_A", 1.0),
    "pump_displacement_m3_rad",
    "pump_leakage_coefficient_m3_s_Pa",
    "pump_mechanical_efficiency",
    "pump_torque_coulomb_Nm",
    "pump_torque_viscous_Nm_s_rad",
    "pump_pressure_friction_stribeck",
    "pump_friction_stribeck_speed_rad_s",
    ("pump_speed_loss_fraction", 0.0),
    "pipe_diameter_m",
    "pipe_length_m",
    "fluid_density_kg_m3",
    "fluid_viscosity_m2_s",
    "pipe_reynolds_laminar",
    "pipe_reynolds_turbulent",
    "valve_discharge_coefficient",
    "orifice_transition_pressure_Pa",
    "valve_smoothing",
    "check_valve_cap_cracking_Pa",
    "check_valve_cap_range_Pa",
    "check_valve_cap_area_max_m2",
    "check_valve_cap_area_leak_m2",
    "check_valve_rod_cracking_Pa",
    "check_valve_rod_range_Pa",
    "check_valve_rod_area_max_m2",
    "check_valve_rod_area_leak_m2",
    "cap_mode",
    "tank_connection_area_m2",
    "tank_pressure_Pa",
    "cylinder_area_cap_m2",
    "cylinder_area_rod_m2",
    "cylinder_dead_volume_cap_m3",
    "cylinder_dead_volume_rod_m3",
    "cylinder_stroke_m",
    "moving_mass_kg",
    "cylinder_damping_N_s_m",
    "cylinder_leak_area_m2",
    "cylinder_leak_discharge_coefficient",
    "end_stop_stiffness_N_m",
    "end_stop_damping_N_s_m",
    "end_stop_smoothing_m",
    "fluid_bulk_modulus_Pa",
    ("gas_fraction", 0.0),
    ("polytropic_index", 1.4),
    "atmospheric_pressure_Pa",
    "load_N",
    "speed_command_rad_s",
    "command_start_s",
    "command_ramp_rate_rad_s2",
    "duration_s",
    # the recorded pump speed as the input (LiftExperiment.speed_input): off, and the
    # index of its table (appended after the last slot)
    ("speed_input_on", 0.0),
    ("speed_input_table_index", 0.0),
)
SLOTS = tuple(s if isinstance(s, str) else s[0] for s in BASE_SLOTS)
#: the thesis's value of each slot an effect re-parameterises
THESIS_VALUES = {s[0]: float(s[1]) for s in BASE_SLOTS if not isinstance(s, str)}
N_PARAMS = len(SLOTS)
for _k, _name in enumerate(SLOTS):
    globals()["P_" + _name.upper()] = _k

# derived signals (outputs) computed by the right-hand side on request
AUX_NAMES = (
    "motor_speed_command_rad_s",
    "controller_output_V",
    "motor_voltage_V",
    "supply_current_A",
    "motor_torque_Nm",
    "motor_friction_torque_Nm",
    "pump_torque_Nm",
    "pump_flow_m3_s",
    "pump_pressure_difference_Pa",
    "pump_outlet_pressure_Pa",
    "pipe_pressure_drop_Pa",
    "flow_leak_m3_s",
    "flow_check_cap_m3_s",
    "flow_check_rod_m3_s",
    "hydraulic_force_N",
    "friction_force_N",
    "end_stop_force_N",
    "bulk_modulus_rod_Pa",
    "bulk_modulus_cap_Pa",
    "volume_rod_m3",
    "volume_cap_m3",
    "flow_compression_rod_m3_s",
    "flow_compression_cap_m3_s",
    "acceleration_m_s2",
    "power_electrical_W",
    "power_motor_copper_W",
    "power_motor_inductance_W",
    "power_motor_conversion_W",
    "power_motor_kinetic_W",
    "power_motor_friction_W",
    "power_pump_shaft_W",
    "power_pump_hydraulic_W",
    "power_pump_loss_W",
    "power_pipe_loss_W",
    "power_leak_loss_W",
    "power_check_valve_loss_W",
    "power_tank_W",
    "power_compression_W",
    "power_cylinder_input_W",
    "power_piston_kinetic_W",
    "power_damping_W",
    "power_friction_W",
    "power_end_stop_W",
    "power_load_W",
    # the motor current the drive delivers: the state i, or with the recorded speed as
    # the input the current the shaft's torque balance requires (eq. 2.12 solved for i)
    "drive_current_A",
)
N_AUX = len(AUX_NAMES)
for _k, _name in enumerate(AUX_NAMES):
    globals()["A_" + _name.upper()] = _k
del _k, _name


@dataclass(frozen=True, eq=False)
class ModelLayout:
    """The whole parameter vector for a set of term effects: the base slots, then one
    block per effect (its parameters, constants and "on" slot, in its declaration's
    order; see :meth:`hafo_id.effects.registry.Effect.block`).

    Attributes
    ----------
    effects : tuple of Effect
        The term effects, in block order.
    slots : tuple of str
        Every slot's name.
    first : dict
        effect name -> index of its block's first slot (the ``b`` of its kernel).
    on : dict
        effect name -> index of its "on" slot.
    off : dict
        slot name -> value with the effect off, for the blocks' slots.
    index : dict
        slot name -> index.

    Layouts compare (and hash) by identity: :func:`model_layout` returns one object
    per set of effects, and the compiled circuits are cached per layout.
    """

    effects: tuple
    slots: tuple[str, ...]
    first: dict
    on: dict
    off: dict
    index: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "index", {n: k for k, n in enumerate(self.slots)})

    @property
    def n_params(self) -> int:
        return len(self.slots)


@lru_cache(maxsize=32)
def model_layout(effects: tuple) -> ModelLayout:
    """The :class:`ModelLayout` of the base slots and the blocks of ``effects`` (term
    effects, e.g. ``hafo_id.effects.term_effects()``).

    Raises
    ------
    ValueError
        When a block's slot name repeats a base slot or another block's.
    """
    slots = list(SLOTS)
    first, on, off = {}, {}, {}
    for eff in effects:
        block = eff.block()
        first[eff.name] = len(slots)
        on[eff.name] = len(slots) + len(block) - 1
        for name, value in block:
            if name in off or name in THESIS_VALUES or name in slots:
                raise ValueError(f"effect {eff.name}: slot {name!r} is already in the parameter vector")
            slots.append(name)
            off[name] = float(value)
    return ModelLayout(tuple(effects), tuple(slots), first, on, off)
