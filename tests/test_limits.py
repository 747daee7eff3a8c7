"""The limits read from the environment (runs/limits.py): one reader for a run's memory and
steps, a sweep's memory and the Dask cluster's patience, each refusing a bad value in one line."""

from __future__ import annotations

import pytest

from linkedftc.batch import cluster
from linkedftc.batch.spec import MAX_SWEEP_GB, max_sweep_bytes
from linkedftc.errors import UsageError
from linkedftc.runs.limits import bytes_text, env_number
from linkedftc.runs.simulation import MAX_RUN_STEPS, max_run_bytes, max_run_steps


def test_unset_is_the_default_and_a_number_is_taken(monkeypatch):
    monkeypatch.delenv("LINKEDFTC_TEST_LIMIT", raising=False)
    assert env_number("LINKEDFTC_TEST_LIMIT", 3.0, "give more") == 3.0
    monkeypatch.setenv("LINKEDFTC_TEST_LIMIT", "2.5")
    assert env_number("LINKEDFTC_TEST_LIMIT", 3.0, "give more") == 2.5
    monkeypatch.setenv("LINKEDFTC_TEST_LIMIT", "1")
    assert env_number("LINKEDFTC_TEST_LIMIT", 3.0, "give more", at_least=1) == 1.0


@pytest.mark.parametrize("text", ["lots", "0", "-3", "nan", "inf", ""])
def test_a_bad_value_is_one_line_naming_the_variable(monkeypatch, text):
    monkeypatch.setenv("LINKEDFTC_TEST_LIMIT", text)
    with pytest.raises(UsageError) as err:
        env_number("LINKEDFTC_TEST_LIMIT", 3.0, "give a positive number")
    assert str(err.value) == f"LINKEDFTC_TEST_LIMIT = {text!r}: give a positive number"


def test_the_four_limits_read_through_it(monkeypatch):
    for name in ("LINKEDFTC_MAX_RUN_GB", "LINKEDFTC_MAX_RUN_STEPS", "LINKEDFTC_MAX_SWEEP_GB",
                 "LINKEDFTC_DASK_LOST_AFTER"):
        monkeypatch.delenv(name, raising=False)
    assert max_run_steps() == MAX_RUN_STEPS and max_sweep_bytes() == int(MAX_SWEEP_GB * 2**30)
    assert max_run_bytes() == 2 * 2**30 and cluster._lost_after() == cluster.LOST_AFTER_S
    monkeypatch.setenv("LINKEDFTC_MAX_RUN_STEPS", "0.5")
    with pytest.raises(UsageError, match="LINKEDFTC_MAX_RUN_STEPS = '0.5': must be a number of steps"):
        max_run_steps()
    monkeypatch.setenv("LINKEDFTC_MAX_SWEEP_GB", "0.5")
    assert max_sweep_bytes() == 2**29


def test_bytes_text_counts_in_powers_of_1024():
    assert [bytes_text(n) for n in (0, 1023, 1024, 10.2 * 2**20, 3 * 2**50, 2**62)] == [
        "0 B", "1.02e+03 B", "1 KiB", "10.2 MiB", "3 PiB", "4.1e+03 PiB"]
