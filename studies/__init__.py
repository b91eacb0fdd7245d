"""Parameter studies: a study file's points (`study_file`), computed locally or on Dask
(`execution`, `cluster`, `tasks`), with their metrics (`metrics`), a resumable results
folder (`store`) and plots (`plots`). The command line (`curvetrack sweep`) is a thin layer
over `execution.run_sweep`.
"""
