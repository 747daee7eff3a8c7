"""linkedftc: fault-tolerant control of two physically linked 2WD mobile robots.

The runtime loads the CasADi functions emitted into ``generated/`` by the SymPy
derivation (``derivation/``) and never imports SymPy itself.

    >>> import linkedftc
    >>> res = linkedftc.simulate(linkedftc.load_scenario("paper-noise-free"))
    >>> res.dominant_sequence, res.windows[1]["final_e_x"], res.to_csv("trajectory.csv")
    >>> study = linkedftc.sweep("paper-monte-carlo", workers=2)
"""

__version__ = "0.1.0"

# The functions live in modules of other names (simulation, sweep_engine), so that no
# submodule import can ever rebind linkedftc.simulate or linkedftc.sweep.
from .result import SimulationResult  # noqa: E402
from .scenario import Scenario, load_scenario, shipped_scenarios  # noqa: E402
from .simulation import simulate  # noqa: E402
from .sweep_engine import SweepResult, sweep  # noqa: E402
from .sweep_spec import load_sweep  # noqa: E402

__all__ = ["__version__", "Scenario", "SimulationResult", "SweepResult", "load_scenario", "load_sweep",
           "shipped_scenarios", "simulate", "sweep"]
