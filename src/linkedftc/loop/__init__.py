"""The closed loop of Fig. 2: the step as one CasADi function (:mod:`.closed_loop`, on the
layouts of :mod:`.structure`, with the cost monitors :mod:`.monitors` and the references
:mod:`.reference`), compiled to C and cached
(:mod:`.compiled`, :mod:`.cache`, ``loop.c``), its numeric inputs (:mod:`.inputs`) and the run
of one scenario (:mod:`.simulation`)."""
