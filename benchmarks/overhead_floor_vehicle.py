"""A trivial pythonfmu slave with the TwoAxleVehicle interface that does no work: half of the
overhead floor of the co-simulation (bench_cosim.py).

Its forces are constant, so the master's contact loop converges in one iteration where the
real pair needs two. With the parameter ``predictor_misses`` set, the first force changes by
1 N at every step, which the master's linear predictor misses: two iterations a step, the
real pair's calls (still no work)."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

CH = [f"{d}_{i}" for i in (1, 2) for d in ("vertical", "lateral")]
LOADS = {"vertical": 64108.35, "lateral": 11256.637006266670}


class FloorVehicle(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for c in CH:
            setattr(self, f"rail_disp_{c}", 0.0)
            self.register_variable(Real(f"rail_disp_{c}", causality=Fmi2Causality.input))
        for c in CH:
            setattr(self, f"force_{c}", LOADS[c.split("_")[0]])
            self.register_variable(Real(f"force_{c}", causality=Fmi2Causality.output))
        for i in (1, 2):
            for d in ("vertical", "lateral"):
                setattr(self, f"dforce_{d}_{i}_ddisp", 0.0)
                self.register_variable(
                    Real(f"dforce_{d}_{i}_ddisp", causality=Fmi2Causality.output)
                )
        for i in (1, 2):
            setattr(self, f"wheel_disp_vertical_{i}", 0.0)
            self.register_variable(Real(f"wheel_disp_vertical_{i}", causality=Fmi2Causality.output))

        self.predictor_misses = False
        self.register_variable(
            Boolean(
                "predictor_misses",
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
            )
        )
        self._steps = 0

    def do_step(self, current_time, step_size):
        if self.predictor_misses:
            self._steps += 1
            self.force_vertical_1 = LOADS["vertical"] + self._steps % 2
        return True
