"""Access to what the derivation emitted into ``generated/``: the model's CasADi functions and
manifest (:mod:`.generated`) and its failure patterns sigma (19)-(21) (:mod:`.patterns`)."""
