"""supercav: dynamics and control of supercavitating underwater vehicles.

Pitch-plane model of a vehicle riding in its own cavity [Cao2011], trim,
analytic and numerical linearization, identification of unprinted parameters,
robust pole placement and exact linear responses.

The package namespace holds the everyday entry points: the parameter dataclasses and
:func:`preset`, :class:`PitchModel`, :func:`trim` (module :mod:`supercav.trimming`),
:func:`linearize` and :class:`LinearModel` (module :mod:`supercav.linearization`),
:func:`place`, :func:`controllability` and :class:`Placement` (package :mod:`supercav.control`).
No function bears the name of a module, so ``import supercav.linearization as lin`` gives the
module and ``supercav.linearize`` the function.  Everything else is imported from its module
(``supercav.simulate.closedloop``, ``supercav.montecarlo``, ``supercav.jobs`` ...; the module map
is in the README and docs/architecture.md).

Examples
--------
>>> import supercav
>>> vehicle, op = supercav.preset("paper")
>>> lm = supercav.linearize(supercav.trim(supercav.PitchModel(vehicle, op)))
>>> lm.state_names, lm.input_names
(('u', 'w', 'q', 'theta', 'z'), ('delta_c', 'delta_f'))
"""

from supercav.vehicle import Body, Cavitator, Fins, MassProperties, OperatingPoint, Vehicle, Water, preset
from supercav.eom import PitchModel
from supercav.trimming import TrimError, TrimPoint, trim
from supercav.linearization import LinearModel, linearize
from supercav.control import Placement, controllability, place

__version__ = "0.1.0"

__all__ = [
    "Body", "Cavitator", "Fins", "MassProperties", "OperatingPoint", "Vehicle", "Water", "preset",
    "PitchModel", "TrimError", "TrimPoint", "trim", "LinearModel", "linearize", "Placement",
    "controllability", "place",
]
