"""The TwoAxleVehicle FMU's model at run time: the vehicle (`vehicle`, `two_rail`), the
rail roughness (`roughness`) and the stepped simulator (`simulator`). Shipped whole inside
the pythonfmu FMU (standard library and numpy only) and used by the scenarios, the native
vehicle's configuration and the tests in Python.
"""
