"""What one run leaves: :class:`~.result.SimulationResult` (the data), its writers, one module
per format (:mod:`.writers`), the run folder written whole or not at all (:mod:`.run_folder`),
the per-window metrics (:mod:`.metrics`) and the paper's figures (:mod:`.plots`)."""
