"""One run: a scenario through the compiled loop into a result (:mod:`.simulation`, and several
scenarios of one loop structure at once in the lane loop, :mod:`.lane_simulation`).  Above the
loop, the scenarios and the outputs, which it composes; below the batch studies that call it."""
