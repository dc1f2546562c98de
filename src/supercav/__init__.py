"""supercav: dynamics and control of supercavitating underwater vehicles.

Pitch-plane model of a vehicle riding in its own cavity [Cao2011], trim,
analytic and numerical linearization, identification of unprinted parameters,
robust pole placement and exact linear responses.

The package namespace holds the everyday entry points: the parameter dataclasses and
:func:`preset`, :class:`PitchModel`, :func:`trim` (module :mod:`supercav.trimming`),
:func:`linearize` and :class:`LinearModel` (module :mod:`supercav.linearization`),
:func:`place`, :func:`controllability` and :class:`Placement` (package :mod:`supercav.control`),
:class:`DesignSpec`, :func:`design_controller` and :class:`Controller` (:mod:`supercav.control.design`),
:func:`simulate_closed_loop`, :class:`SimulationSpec`, :class:`Actuator` and :class:`TimeResponse`
(:mod:`supercav.simulate`), and :func:`load_config` (:mod:`supercav.io.config`).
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

from supercav._lazy import lazy_names

__version__ = "0.1.0"

#: The public names of the package and the module that defines each: imported on first use, so that
#: ``import supercav.io.cli`` (every command's start, ``supercav --version``) does not import scipy.
_LAZY = {
    **dict.fromkeys(("Body", "Cavitator", "Fins", "MassProperties", "OperatingPoint", "Vehicle", "Water", "preset"),
                    "supercav.vehicle"),
    "PitchModel": "supercav.eom",
    **dict.fromkeys(("TrimError", "TrimPoint", "trim"), "supercav.trimming"),
    **dict.fromkeys(("LinearModel", "linearize"), "supercav.linearization"),
    **dict.fromkeys(("Placement", "controllability", "place"), "supercav.control"),
    **dict.fromkeys(("Controller", "DesignSpec", "design_controller"), "supercav.control.design"),
    "TimeResponse": "supercav.simulate.response",
    **dict.fromkeys(("Actuator", "SimulationSpec", "simulate_closed_loop"), "supercav.simulate.closedloop"),
    "load_config": "supercav.io.config",
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_names("supercav", _LAZY, globals())
