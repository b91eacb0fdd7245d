"""The CurvedTrack FMU's model at run time: the model file reader (`model_file`), the
first-order hold's coefficients of a step, exact or derived near an exact one (`hold`),
and the time steppers of fixed (`stepper`) and rolling (`rolling`) contacts, and of rolling
contacts over changed supports (`local`, whose `local.track_stepper` picks the one a model
file needs). Shipped whole inside
the pythonfmu FMU (standard library and numpy only) and used by the build and the
co-simulation master in Python.
"""
