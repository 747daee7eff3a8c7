"""Software in the loop: the exported controller, built with its own Makefile as a static library,
linked into a program (``templates/sil.c``) with the exported plant, run on a scenario's inputs
(sensor noise and the true failure pattern of every step, :class:`linkedftc.loop.input_stream.InputStream`)
and compared with ``linkedftc simulate`` of the same scenario.

Nothing here imports the compiled loop's code: the program is C from the export alone.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import LinkedFTCError
from ..interrupts import run_child
from ..scenarios.loop_inputs import input_stream
from .controller import exported_structure
from .controller_c import write_controller
from .ctext import template
from .parameters import output_signals
from .plant import plant_files

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult
    from ..scenarios.scenario import Scenario

#: The strict flags of the exported Makefile, for the SIL program too.
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


class BuildError(LinkedFTCError):
    """The exported C did not build (the compiler's message is in the text)."""


@dataclass(frozen=True)
class Comparison:
    """How the SIL run's rows differ from the simulation's, column by column (max |difference|)."""

    rows: int
    max_abs: dict[str, float]

    @property
    def worst(self) -> tuple[str, float]:
        """The column with the largest difference, and that difference."""
        name = max(self.max_abs, key=lambda k: self.max_abs[k])
        return name, self.max_abs[name]


def build(sc: Scenario, folder: Path, cc: str = "cc", cflags: str = "-O2") -> Path:
    """Export ``sc``'s controller into ``folder``, ``make CC=cc CFLAGS=cflags`` it, then build the
    SIL program against the plant written beside it; the program's path."""
    write_controller(sc, folder)
    for name, text in plant_files(sc).items():
        (folder / name).write_text(text, encoding="utf-8")
    (folder / "sil.c").write_text(template("sil.c").template, encoding="utf-8")
    _run(["make", "-s", f"CC={cc}", f"CFLAGS={cflags}"], folder)
    _run([cc, *STRICT, *cflags.split(), "sil.c", "linkedftc_plant.c", "lfp_casadi.c", "liblinkedftc_controller.a",
          "-lm", "-o", "sil"], folder)
    return folder / "sil"


def _run(cmd: list[str], cwd: Path) -> None:
    if shutil.which(cmd[0]) is None:
        raise BuildError(f"building the exported C needs '{cmd[0]}' on PATH; install it "
                         "(e.g. apt-get install make gcc)")
    proc = run_child(cmd, cwd=cwd, capture_output=True, text=True)  # a stop lets make and cc clean up
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed in {cwd}:\n{(proc.stderr or proc.stdout)[-3000:]}")


def run(sc: Scenario, program: Path, steps: int | None = None) -> dict[str, np.ndarray]:
    """Run the SIL program on ``sc``'s inputs for ``steps`` steps (default: its duration); the
    logged columns by name (t, the measured signals' names, the torques, active_law, the outputs)."""
    st = exported_structure(sc)
    n = steps or int(round(sc.duration / sc.dt))
    log_every = max(1, int(round(sc.logging.interval / sc.dt)))
    U = input_stream(sc).next(0, n)
    work = program.parent
    inputs, output = work / "sil-inputs.bin", work / "sil-log.bin"
    np.concatenate([np.asarray(sc.initial.values, dtype=float), U.ravel()]).tofile(inputs)
    proc = run_child([str(program), str(inputs), str(output), str(n), str(log_every)], capture_output=True,
                     text=True)
    if proc.returncode != 0:
        raise BuildError(f"the SIL program failed: {proc.stderr.strip()}")
    names = ["t", *st.measured_signals, *st.chain.torques, "active_law", *(s.name for s in output_signals(st))]
    data = np.fromfile(output).reshape(-1, len(names))
    return {name: data[:, i] for i, name in enumerate(names)}


def compare(sil: dict[str, np.ndarray], result: SimulationResult) -> Comparison:
    """Max |difference| per column between the SIL run and a SimulationResult, over the rows both have."""
    rows = min(len(sil["t"]), len(result.column("t")))
    out = {}
    for name, values in sil.items():
        ref = result.column(name)[:rows]
        out[name] = float(np.max(np.abs(values[:rows] - ref))) if rows else 0.0
    return Comparison(rows, out)


def compilers() -> list[str]:
    """The C compilers on PATH among gcc and clang."""
    return [cc for cc in ("gcc", "clang") if shutil.which(cc)]
