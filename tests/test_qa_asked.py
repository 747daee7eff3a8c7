"""What a user asked for and did not get is named (found trying the merged issue-17/20 work as a stranger).

- ``simulate --gamma 5 --set switching.gamma=4``: one of the two values is not used;
- ``simulate --set gains.k4=3 --set gains.k4=5``: the first is not used;
- ``export ... --set noise.std=0.1`` (or ``verdict.*``, ``slip.*``, ...): the exported part has no such thing.
"""

from __future__ import annotations

import json

from linkedftc.cli import main


def _simulate(capsys, tmp_path, *args):
    out = tmp_path / "run"
    code = main(["simulate", "paper", "--duration", "1", *map(str, args), "--no-plots", "--quiet", "--out", str(out)])
    return code, capsys.readouterr().err, json.loads((out / "summary.json").read_text())


def test_an_option_that_a_set_of_the_same_key_overrides_is_named(capsys, tmp_path):
    code, err, s = _simulate(capsys, tmp_path, "--gamma", 5, "--set", "switching.gamma=4")
    assert code == 0
    assert s["parameters"]["switching.gamma"] == {"value": 4.0, "unit": "1/s", "source": "--set"}
    said = [n for n in s["notices"] if "--gamma 5" in n]
    assert len(said) == 1 and "not used" in said[0] and "switching.gamma=4" in said[0], s["notices"]
    assert f"linkedftc simulate: notice: {said[0]}" in err.splitlines()


def test_a_set_repeated_with_another_value_is_named(capsys, tmp_path):
    code, err, s = _simulate(capsys, tmp_path, "--set", "gains.k4=3", "--set", "gains.k4=5")
    assert code == 0
    assert s["parameters"]["gains.k4"]["value"] == 5.0
    said = [n for n in s["notices"] if "gains.k4=3" in n]
    assert len(said) == 1 and "not used" in said[0] and "gains.k4=5" in said[0], s["notices"]


def test_a_set_repeated_with_the_same_value_says_nothing(capsys, tmp_path):
    code, err, s = _simulate(capsys, tmp_path, "--seed", 1, "--set", "noise.seed=1")
    assert code == 0
    assert not any("not used" in n for n in s["notices"]), s["notices"]


def test_export_names_what_the_exported_part_does_not_use(capsys, tmp_path):
    out = tmp_path / "ctl"
    code = main(["export", "controller", "paper", "--out", str(out), "--set", "verdict.share=0.8",
                 "--set", "noise.seed=3", "--set", "gains.k4=5", "--set", "model=friction"])
    err = capsys.readouterr().err.splitlines()
    assert code == 0 and (out / "linkedftc_controller.h").is_file()
    notices = [line for line in err if line.startswith("linkedftc export controller: notice: ")]
    assert any("--set verdict.share=0.8: no effect on the exported controller" in n for n in notices), err
    assert any("--set noise.seed=3: no effect on the exported controller" in n for n in notices), err
    assert not any("gains.k4" in n for n in notices), err  # the controller's own gain: used
    # a model changed by --set: the old model's [parameters] do not carry, as simulate says
    assert any("model nominal -> friction" in n and "[parameters]" in n for n in notices), err


def test_export_the_plant_uses_no_gain_and_the_controller_no_failure():
    from linkedftc.commands.export import unused_override
    from linkedftc.scenarios.scenario import load_scenario

    sc = load_scenario("paper-hardware")
    assert "controller" in unused_override("plant", "gains.k4", sc)
    assert unused_override("plant", "failures[1].time", sc) is None
    assert unused_override("plant", "plant.m1", sc) is None
    assert "set plant.m1" in unused_override("plant", "parameters.m1", sc)  # [plant] gives the plant its own m1
    assert unused_override("plant", "parameters.d", sc) is None  # [plant] leaves d to [parameters]
    assert unused_override("controller", "parameters.m1", sc) is None
    assert "plant" in unused_override("controller", "failures[1].time", sc)
    assert unused_override("controller", "failures[1].time", sc, check=True) is None  # --check runs the schedule
    assert unused_override("controller", "noise.std", sc) is None  # the memory monitor's start mu0
    assert unused_override("controller", "noise.std", load_scenario("paper")) is not None


def test_a_cut_csv_beside_a_damaged_npz_is_one_line_without_numpys_advice(capsys, tmp_path):
    code, _, _ = _simulate(capsys, tmp_path)
    run = tmp_path / "run"
    (run / "trajectory.npz").write_bytes(b"PK\x03\x04 cut")
    text = (run / "trajectory.csv").read_text()
    (run / "trajectory.csv").write_text(text[:text.index("\n", 2000) + 1] + "0.5,1,2\n")
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "both trajectory files are damaged" in err[0], err
    assert "usecols" not in err[0] and "the number of columns changed" in err[0]


def test_a_sweep_not_judged_is_not_the_failure_expected(capsys, tmp_path):
    """As for `simulate --expect-verdict fail`, a sweep none of whose runs was judged (no window
    lasted the settling time) is not a known failure that stays one: exit 4."""
    spec = tmp_path / "short.toml"
    spec.write_text('base = "paper"\ndescription = "too short to judge"\n[set]\nduration = 1.0\n'
                    '[grid]\n"gains.k1" = [1.0]\n')
    args = ["sweep", str(spec), "--workers", "1", "--no-plots", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a"), "--expect-verdict", "fail"]) == 4
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("verdict: NOT JUDGED")
    assert main([*args, "--out", str(tmp_path / "b"), "--expect-verdict", "pass"]) == 4


def test_a_key_written_under_a_table_header_by_mistake_is_found_there(tmp_path):
    """A [verdict] table written at the top of a copy of paper.toml takes every key below it:
    'dt: missing; add dt = 0.001' sent the user to add what the file has."""
    import pytest

    from linkedftc.errors import UsageError
    from linkedftc.scenarios.scenario import SCENARIO_DIR, load_scenario

    path = tmp_path / "mine.toml"
    path.write_text("[verdict]\nshare = 0.8\n" + (SCENARIO_DIR / "paper.toml").read_text())
    with pytest.raises(UsageError) as err:
        load_scenario(path)
    assert "is inside [verdict]" in str(err.value) and "above the first [table]" in str(err.value), err.value


def test_the_report_says_which_values_the_run_changed_beside_the_files_description(capsys, tmp_path):
    """paper.toml's description says 'its verdict FAILS by design'; the report of `--monitor memory`
    showed it above PASSED with no word that this run is not the file's."""
    code, _, _ = _simulate(capsys, tmp_path, "--monitor", "memory", "--set", "gains.k4=3.5")
    head = (tmp_path / "run" / "report.html").read_text().split("<h2>")[0]
    assert "this run changes it:" in head
    assert "monitor.name = memory (--monitor)" in head and "gains.k4 = 3.5 (--set)" in head
    assert "duration = 1 (--duration)" in head


def test_a_run_of_the_file_as_it_is_says_no_change(capsys, tmp_path):
    out = tmp_path / "plain"
    assert main(["simulate", "single-noise-free", "--no-plots", "--quiet", "--out", str(out)]) == 0
    assert "this run changes it" not in (out / "report.html").read_text().split("<h2>")[0]


def test_a_scenario_file_without_toml_in_its_name_is_read_as_sweep_reads_a_spec(tmp_path, monkeypatch):
    """`simulate mine` with a file `mine` here said 'unknown scenario mine' (a sweep spec is read)."""
    from linkedftc.scenarios.scenario import SCENARIO_DIR, load_scenario

    (tmp_path / "mine").write_text((SCENARIO_DIR / "single-noise-free.toml").read_text())
    monkeypatch.chdir(tmp_path)
    assert load_scenario("mine").name == "single-noise-free"
    assert load_scenario("paper").description.startswith("Section 4.1")  # a shipped name stays the shipped one


def test_a_stop_signal_during_a_child_lets_the_child_clean_up(tmp_path):
    """SIGTERM to `export`/`simulate` while a C compiler runs: subprocess.run SIGKILLs the
    compiler driver, whose cc1/as go on and leave their cc*.s, cc*.o in TMPDIR; run_child gives
    it SIGTERM first, so it removes its own temporary files."""
    import signal

    import pytest

    from linkedftc.interrupts import run_child

    mark = tmp_path / "child-temp"
    script = f"trap 'rm -f {mark}; exit 143' TERM; touch {mark}; sleep 5 & wait"

    def stop(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, stop)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.5)
        with pytest.raises(KeyboardInterrupt):
            run_child(["sh", "-c", script], capture_output=True, text=True)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert not mark.exists()
    assert run_child(["sh", "-c", "echo ok"], capture_output=True, text=True).stdout == "ok\n"


def test_force_replaces_only_a_folder_of_the_same_kind(capsys, tmp_path):
    """`export controller paper --out RUN --force` replaced a simulated run's folder with C sources
    (both carry linkedftc's marker); and `simulate --out CTL --force` the other way round."""
    _simulate(capsys, tmp_path)
    run, ctl = tmp_path / "run", tmp_path / "ctl"
    assert main(["export", "controller", "paper", "--out", str(run), "--force"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--force replaces only a folder of the same kind" in err[-1] and (run / "summary.json").is_file(), err
    assert main(["export", "controller", "paper", "--out", str(ctl)]) == 0
    assert main(["export", "controller", "paper", "--out", str(ctl), "--force"]) == 0  # its own kind: replaced
    capsys.readouterr()
    assert main(["simulate", "paper", "--duration", "1", "--quiet", "--out", str(ctl), "--force"]) == 2
    assert "--force replaces only a folder of the same kind" in capsys.readouterr().err
    assert (ctl / "linkedftc_controller.h").is_file()


def test_a_sweep_whose_errors_were_not_judged_says_so(capsys, tmp_path):
    """`verdict: PASSED — 2 of 2 runs passed (identified 100 %)` for runs shorter than error_settle:
    simulate flags 'error not judged'; the sweep said nothing of compensation."""
    spec = tmp_path / "short.toml"
    spec.write_text('base = "paper-noise-free"\ndescription = "shorter than error_settle"\n[set]\nduration = 4.0\n'
                    '[grid]\n"gains.k1" = [1.0]\n')
    assert main(["sweep", str(spec), "--workers", "1", "--no-plots", "--quiet", "--out", str(tmp_path / "a")]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("verdict: PASSED — 1 of 1 runs passed (identified 100 %)")
    assert "compensation not judged" in last, last


def test_report_of_an_exported_library_names_what_it_is(capsys, tmp_path):
    """`report CTL` said 'no .linkedftc-run marker' of a folder that has one (export controller's)."""
    ctl = tmp_path / "ctl"
    assert main(["export", "controller", "paper", "--out", str(ctl)]) == 0
    capsys.readouterr()
    assert main(["report", str(ctl)]) == 2
    line = capsys.readouterr().err.strip()
    assert "no .linkedftc-run marker" not in line and "`linkedftc export controller` wrote it" in line, line
