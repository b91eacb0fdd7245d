"""curvetrack: the command line over the chain ``curvetrack_core`` → ``fmu_src`` →
``vehicle_demo``. Run ``curvetrack --help`` (or ``python -m curvetrack``)."""
