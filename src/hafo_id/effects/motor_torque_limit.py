"""Effect ``motor_torque_limit``: the drive's current (hence torque) limit.

``V = sat(u - K_lim (ramp(i - i_max) - ramp(-i - i_max)), -V_s, V_s)``

A proportional current limiter ahead of the supply saturation: above ``i_max`` the
drive pulls its voltage down with gain ``K_lim`` (V/A), so the current settles
``~ (u - V_needed) / K_lim`` above the limit and the torque at ``K_t i_max``.  The
anti-windup sees the limited voltage, so the speed integrator does not wind up.
The EC 45 flat 370426 datasheet gives 3.8 A maximum current (154 mNm).

With the cascaded drive (``drive_current_mode`` 1, components/motor.py) the same
limit clamps the current the speed PI commands, ``|i_ref| <= i_max`` (C1 corner of
``smoothing_A``), and the current settles at ``i_max`` itself; ``gain_V_A`` is then
unused.  The diagnosis fits this candidate with either drive (``diagnosis.drive_architecture``).
"""

from __future__ import annotations

from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter


def _apply(slots: dict, v: dict) -> None:
    slots["current_limit_on"] = 1.0
    slots["current_limit_A"] = v["current_limit_A"]
    slots["current_limit_gain_V_A"] = v["gain_V_A"]
    slots["current_limit_smoothing_A"] = v["smoothing_A"]


EFFECT = register(Effect(
    name="motor_torque_limit",
    summary="the drive's current (torque) limit",
    physics=__doc__,
    parameters=(
        Parameter("current_limit_A", "A", "current limit i_max", value=3.8, lower=0.05, upper=50.0,
                  # a threshold: from a start where it is never reached the data do not
                  # depend on it (a start problem), so four starts across its active range
                  hint=Hint(15.0, 0.5, 45.0, starts=(1.5, 2.5, 3.5, 5.0))),
        Parameter("gain_V_A", "V/A", "limiter gain K_lim", value=50.0, lower=1.0, upper=1e4),
        Parameter("smoothing_A", "A", "C1 corner width", value=0.05, lower=1e-4, upper=1.0),
    ),
    apply=_apply,
    sets=("current_limit_on", "current_limit_A", "current_limit_gain_V_A", "current_limit_smoothing_A"),
))
