"""Control layer: robust pole placement, LQR, controllability, loop margins, gain schedules."""

from supercav._lazy import lazy_names

#: The public names and the module of each, imported on first use: the command line reads the names of the
#: controllers (:mod:`supercav.control.names`) without importing scipy.
_LAZY = {
    **dict.fromkeys(("Controllability", "LoopMargins", "LQRResult", "closed_loop", "controllability", "loop_margins",
                     "lqr", "normal_form_poles"), "supercav.control.core"),
    **dict.fromkeys(("Placement", "place"), "supercav.control.placement"),
}

__all__ = ["Controllability", "Placement", "controllability", "place", "closed_loop", "normal_form_poles",
           "LQRResult", "lqr", "LoopMargins", "loop_margins"]

__getattr__, __dir__ = lazy_names("supercav.control", _LAZY, globals())
