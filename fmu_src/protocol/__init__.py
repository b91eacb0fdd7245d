"""The FMI protocol of the project's pythonfmu slaves (`slave.TableSlave` over
`guard.Guard`), shipped whole inside every pythonfmu FMU: standard library, numpy and
pythonfmu only.
"""

#: Resource file of the pythonfmu registration, generated from the model's variable table
#: (`fmu_src.variables.rows_json`).
VARIABLES_FILE = "variables.json"
VARIABLES_SCHEMA = "curvetrack-variables/1"
