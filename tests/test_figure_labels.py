"""The failure instants' labels above Figs. 5-7 (outputs/figure_kit.failure_lines): written out where they fit,
sigma_(k) of the bank where a long chain's patterns would run into each other."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from linkedftc.outputs.figure_kit import failure_lines, new_figure


def _run(patterns: list[str], every: float) -> SimpleNamespace:
    pat = [SimpleNamespace(label=p) for p in patterns]
    failures = [SimpleNamespace(time=every * i, pattern=p) for i, p in enumerate(pat)]
    return SimpleNamespace(scenario=SimpleNamespace(failures=failures, bank=pat), t=np.array([0.0, every * len(pat)]))


def _labels(res) -> list[str]:
    ax = new_figure(figsize=(4.5, 2)).subplots()  # one column of Fig. 7
    failure_lines(ax, res, labelled=True)
    return [t.get_text() for t in ax.texts]


def test_short_patterns_are_written_out_and_long_ones_named_by_their_law():
    assert _labels(_run(["1111", "0111", "0101"], 100.0)) == [r"$\sigma$ = 0111", r"$\sigma$ = 0101"]
    ten = ["1" * 10, "0011111111", "1000111111", "1100000000", "0111000000"]  # offset-chain-5's, 40 s apart
    assert _labels(_run(ten, 40.0)) == [rf"$\sigma_{{({k})}}$" for k in range(2, 6)]
