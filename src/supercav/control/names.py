"""The names of the controllers a configuration or a command may ask for (no import beyond this module: the
command line builds its parser from them)."""

#: ``[simulation] controller`` and ``--controller``: robust placement, LQR, a given gain, none, a gain schedule.
CONTROLLERS = ("place", "lqr", "gain", "none", "schedule")
