"""Parameter sets of the model: Table 2.3 of the thesis as ``prototype.yaml``.

>>> from hafo_id.parameters import load_parameters
>>> p = load_parameters("prototype", overrides={"cylinder_leak_area_m2": 1.39e-7})
"""

from hafo_id.parameters.loader import Parameters, load_parameters, load_ratings, save_parameters
from hafo_id.parameters.spec import NAMES, SPEC_BY_NAME, SPECS
from hafo_id.parameters.vocabulary import Hint, LabPrior, Parameter

#: Table 2.4, "Simulation area" column: leakage orifice area by commanded speed [rpm -> m2].
THESIS_LEAK_AREA_M2_BY_SPEED_RPM: dict[int, float] = {800: 6e-8, 1400: 1e-7, 2000: 1.39e-7}

__all__ = ["Parameters", "load_parameters", "load_ratings", "save_parameters", "NAMES",
           "SPECS", "SPEC_BY_NAME", "Parameter", "Hint", "LabPrior", "THESIS_LEAK_AREA_M2_BY_SPEED_RPM"]
