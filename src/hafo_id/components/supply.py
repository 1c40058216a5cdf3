"""Supply: the battery as an ideal voltage source (thesis §2.3, Fig. 2.5).

The prototype ran from a 6-cell lithium-polymer pack ("The battery was a 23V
(Thunder Power 2250mAh 22.2V ...)", §2.3).  Modelled as a stiff voltage source at
``supply_voltage_V``: no internal resistance, no state of charge.  The speed
controller is treated as a lossless converter, so the current drawn from the
supply is ``V_motor * i_motor / V_supply`` and the electrical input power is
``V_motor * i_motor``.
"""

from __future__ import annotations

from hafo_id._jit import kernel


@kernel
def supply_current_A(motor_voltage_V, motor_current_A, supply_voltage_V):
    """Battery current of a lossless drive: power balance ``V_s i_s = V_m i_m``."""
    return motor_voltage_V * motor_current_A / supply_voltage_V


@kernel
def electrical_power_W(motor_voltage_V, motor_current_A):
    """Electrical power delivered to the motor terminals (= drawn from the supply)."""
    return motor_voltage_V * motor_current_A
