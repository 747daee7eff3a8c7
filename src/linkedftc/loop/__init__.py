"""The closed loop of Fig. 2: the step as one CasADi function (:mod:`.closed_loop`, on the
layouts of :mod:`.structure`, with the cost monitors :mod:`.monitors` and the references
:mod:`.reference`), compiled to C and cached (:mod:`.compiled`, :mod:`.cache`, ``loop.c``) and
its per-step input stream (:mod:`.input_stream`).  The loop takes plain data: it imports no
scenario, result or run (a scenario's numbers are read by :mod:`linkedftc.scenarios.loop_inputs`,
a run is :mod:`linkedftc.runs.simulation`)."""
