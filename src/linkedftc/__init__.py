"""linkedftc: fault-tolerant control of two physically linked 2WD mobile robots.

The runtime loads the CasADi functions emitted into ``generated/`` by the SymPy
derivation (``derivation/``) and never imports SymPy itself.

    >>> import linkedftc
    >>> res = linkedftc.simulate(linkedftc.load_scenario("paper-noise-free"))
    >>> res.dominant_sequence, res.windows[1]["final_e_x"], res.to_csv("trajectory.csv")
    >>> study = linkedftc.sweep("paper-monte-carlo", workers=2)

``import linkedftc`` itself is light: the names below load their modules (NumPy, CasADi) on
first use, so the command line starts fast and a Ctrl-C while it loads them is caught by
:func:`linkedftc.cli.main` (one line, exit 130) instead of printing a traceback.
"""

__version__ = "0.1.0"

#: public name -> the module that defines it.  The functions live in modules of other names
#: (runs.simulation, batch.engine), so that no submodule import can ever rebind linkedftc.simulate
#: or linkedftc.sweep.
_LAZY = {
    "SimulationResult": "outputs.result",
    "save_run": "outputs.writers",
    "Scenario": "scenarios.scenario",
    "load_scenario": "scenarios.scenario",
    "shipped_scenarios": "scenarios.scenario",
    "simulate": "runs.simulation",
    "SweepResult": "batch.sweep_result",
    "sweep": "batch.engine",
    "load_sweep": "batch.spec",
}

__all__ = ["__version__", *sorted(_LAZY)]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'linkedftc' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
