"""What a simulated run's sensors gave: the logged (true) state plus the run's sensor noise,
drawn again from the scenario's seed exactly as the loop drew it (loop/input_stream.py,
``InputStream``: one draw per step and measured signal, in step order).

A diagnosis wants the measurement the controller saw, not a fresh noise: the commanded torques
were computed from that measurement, and a log of a real robot holds exactly that pair.  With
it, the offline monitor reproduces the loop's own identification to the millisecond
(tests/test_diagnose.py); with independent noise of the same size, the ties between nearly
equivalent laws fall differently.
"""

from __future__ import annotations

import numpy as np

from ..model.generated import model_chain
from ..scenarios.loop_inputs import input_stream


def measured_columns(run) -> dict[str, np.ndarray]:
    """The measured signals (q then eta: ``x, y, theta2, theta1, v2, omega1`` for the paper) at
    the logged rows of ``run`` (a :class:`~linkedftc.outputs.run_reader.RunRecord`)."""
    sc = run.load_scenario()
    signals = model_chain(sc.model).measured_signals
    cols = {s: np.asarray(run.columns[s], dtype=float) for s in signals}
    stream = input_stream(sc)
    if not stream.noisy or not len(run.t):
        return cols
    steps = np.rint(np.asarray(run.t) / sc.dt).astype(np.int64)
    noise = stream.next(0, int(steps[-1]) + 1)[steps, :stream.n_noise]
    return {s: cols[s] + noise[:, j] for j, s in enumerate(signals)}
