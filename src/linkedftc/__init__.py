"""linkedftc: fault-tolerant control of two physically linked 2WD mobile robots.

The runtime loads the CasADi functions emitted into ``generated/`` by the SymPy
derivation (``derivation/``) and never imports SymPy itself.

    >>> import linkedftc
    >>> res = linkedftc.simulate(linkedftc.load_scenario("paper-noise-free"))
    >>> res.dominant_sequence, res.windows[1]["final_e_x"], res.to_csv("trajectory.csv")
"""

__version__ = "0.1.0"

_LAZY = {
    "simulate": ("linkedftc.simulate", "simulate"),
    "SimulationResult": ("linkedftc.result", "SimulationResult"),
    "load_scenario": ("linkedftc.scenario", "load_scenario"),
    "Scenario": ("linkedftc.scenario", "Scenario"),
    "shipped_scenarios": ("linkedftc.scenario", "shipped_scenarios"),
    "sweep": ("linkedftc.sweep", "sweep"),
    "SweepResult": ("linkedftc.sweep", "SweepResult"),
    "load_sweep": ("linkedftc.sweep_spec", "load_sweep"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    # Lazy, so that `linkedftc derive` and friends do not load the runtime they do not use.
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'linkedftc' has no attribute '{name}'")
