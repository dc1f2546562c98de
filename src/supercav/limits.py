"""The physical and computing bounds that more than one module checks, each written once with its reason.

No imports: the command line checks its flags against these before it imports the model.
"""

__all__ = ["MAX_SPEED_M_S", "SPEED_REASON", "MAX_T_END_S", "T_END_REASON", "MAX_SAMPLES", "MAX_CHUNK_SIZE",
           "MAX_WORKERS"]

#: Largest speed [m/s] of an operating point, a grid, a ramp or an initial offset: the model is incompressible.
MAX_SPEED_M_S = 1500.0
#: Why :data:`MAX_SPEED_M_S`.
SPEED_REASON = "the model is incompressible: below the speed of sound in water"
#: Longest simulated time [s] of a run, a Monte Carlo sample's run or a speed ramp.
MAX_T_END_S = 3600.0
#: Why :data:`MAX_T_END_S`.
T_END_REASON = "an hour of vehicle time; a supercavitating run lasts seconds to minutes"
#: Largest Monte Carlo run: 10^12 samples (at about 40 us per sample 1.3 years of one core).
MAX_SAMPLES = 10**12
#: Largest Monte Carlo chunk: a chunk is held in memory while it is computed (about 1 kB per sample with its
#: reasons).
MAX_CHUNK_SIZE = 10_000_000
#: Most worker processes of a local Dask cluster.
MAX_WORKERS = 1024
