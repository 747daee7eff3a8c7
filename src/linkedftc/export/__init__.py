"""Out of the simulator (issue 20): the sampled controller as embeddable C (:mod:`.controller`,
:mod:`.controller_c`, C99 from CasADi's code generator adapted by :mod:`.codegen`), the plant
(:mod:`.plant`) and both as FMI 2.0 co-simulation units (:mod:`.fmu`); every name, unit and
order from the model's manifest (:mod:`.parameters`).  The C templates are package data."""
