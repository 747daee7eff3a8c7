"""`linkedftc diagnose`: the monitor offline on logs with known truth (run folders, CSVs, bags
made from simulated runs, with dropouts, stamp jitter and clock offsets added), and the logs
it refuses with one line.

The measurement in these logs is what the run's sensors gave (its state plus its own noise,
std 0.025, logs/measurement.py): with it the offline monitor reproduces the loop's own
identification to the millisecond (test_the_run_folder_reproduces_the_loop)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import linkedftc
from linkedftc.cli import main
from linkedftc.errors import UsageError
from linkedftc.logs.diagnosis import diagnose
from linkedftc.logs.reading import read_recording
from linkedftc.logs.recording import Recording, truth_changes
from linkedftc.scenarios.loop_inputs import input_stream

#: The paper's five windows, 8 s each instead of 100 s (the memory monitor needs about 1 s).
FAST = {"duration": 40.0, "monitor.name": "memory", "logging.commanded": True, "logging.interval": 0.001,
        **{f"failures[{i}].time": 8.0 * i for i in range(1, 5)}}
#: The paper with the memory monitor, logged at the controller's rate with the commands.
PAPER = {"monitor.name": "memory", "logging.commanded": True, "logging.interval": 0.001}
BANK = ["1111", "0111", "0101", "0110", "1100"]
Q, ETA, U = ("x", "y", "theta2", "theta1"), ("v2", "omega1"), ("u_1r", "u_1l", "u_2r", "u_2l")


def _simulate(overrides):
    sc = linkedftc.load_scenario("paper").with_overrides(overrides)
    return sc, linkedftc.simulate(sc, progress=False)


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("diag")
    sc, res = _simulate(FAST)
    res.save(tmp / "run", plots=False)
    return sc, res, tmp / "run"


def _scenario():
    return linkedftc.load_scenario("paper").with_overrides({"monitor.name": "memory"})


def measured(sc, res) -> dict[str, np.ndarray]:
    """The run's measured signals at its rows (logged at every step), drawn here from its seed."""
    noise = input_stream(sc).next(0, len(res.t))[:, :6]
    out = {n: res.column(n) + noise[:, j] for j, n in enumerate(Q + ETA)}
    return {**out, **{n: res.column(n) for n in U}}


def perturbed(t, cols, truth, rng, *, drop=0.05, jitter=1e-4):
    """A share ``drop`` of the samples lost, the stamps jittered uniformly within +-``jitter``."""
    keep = np.sort(np.concatenate([[0], 1 + np.flatnonzero(rng.random(len(t) - 1) >= drop)]))
    return (t[keep] + rng.uniform(-jitter, jitter, len(keep)), {n: v[keep] for n, v in cols.items()},
            np.asarray(truth)[keep])


def recording(t, cols, truth) -> Recording:
    st = lambda names: np.column_stack([cols[n] for n in names])  # noqa: E731
    return Recording("nominal", "test", t, st(Q), st(ETA), st(U), truth_changes(t, truth))


def _write_csv(path, t, cols, truth=None, header=None):
    names = ["t", *Q, *ETA, *U]
    data = np.column_stack([t, *(cols[n] for n in names[1:])])
    lines = [(header or ",".join(names)) + (",true_pattern" if truth is not None else "")]
    for i, row in enumerate(data):
        lines.append(",".join(f"{v:.17g}" for v in row) + (f",{truth[i]}" if truth is not None else ""))
    path.write_text("\n".join(lines) + "\n")
    return path


def own_delays(res):
    return [w["time_to_hold_true_law"] for w in res.windows]


def delays(s):
    return [w["time_to_hold_true_law"] for w in s["windows"]]


def test_the_run_folder_reproduces_the_loop(fast_run):
    """From the run's own measurement and commands, the same switches as the loop, to 5 ms."""
    _, res, folder = fast_run
    s = diagnose(read_recording(folder, "nominal", BANK), _scenario()).summary()
    assert s["all_identified"] and [w["identified_law"] for w in s["windows"]] == [1, 2, 3, 4, 5]
    assert [w["recorded_time_to_hold_true_law"] for w in s["windows"]] == pytest.approx(own_delays(res))
    assert delays(s) == pytest.approx(own_delays(res), abs=5e-3)
    assert s["switches"] == len(res.events) and s["speed"]["backend"] == "compiled C"


def test_the_paper_with_dropouts_and_jitter_within_the_loops_delays():
    """`simulate paper --monitor memory`, logged at 1 kHz: 5 % of the samples dropped, the stamps
    jittered by up to 0.1 ms.  Every failure is identified, none later than the loop's slowest
    identification in the same run plus 0.1 s (figures for seeds 1-3: docs/choices.md)."""
    sc, res = _simulate(PAPER)
    truth = np.asarray(BANK)[res.true_pattern - 1]
    t, cols, truth = perturbed(res.t, measured(sc, res), truth, np.random.default_rng(1))
    s = diagnose(recording(t, cols, truth), _scenario()).summary()
    got, own = delays(s), own_delays(res)
    assert s["all_identified"] and [w["identified_law"] for w in s["windows"]] == [1, 2, 3, 4, 5], s["windows"]
    assert max(got) <= max(own) + 0.1, (got, own)
    assert s["sampling"]["max_period"] >= 1.8e-3  # the dropouts are there


def test_diagnose_command_on_a_csv_json_and_report(fast_run, tmp_path, capsys):
    sc, res, _ = fast_run
    truth = np.asarray(BANK)[res.true_pattern - 1]
    log = _write_csv(tmp_path / "log.csv", res.t, measured(sc, res), truth)
    assert main(["diagnose", str(log), "--monitor", "memory", "--json", "--out", str(tmp_path / "d")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["all_identified"] and len(s["windows"]) == 5
    assert delays(s) == pytest.approx(own_delays(res), abs=5e-3)
    assert {p.name for p in (tmp_path / "d").iterdir()} >= {"diagnosis.json", "identified.csv", "report.html"}
    html = (tmp_path / "d" / "report.html").read_text()
    assert "every failure identified" in html and "<svg" in html
    ident = (tmp_path / "d" / "identified.csv").read_text().splitlines()
    assert ident[0] == "t_start,t_end,law,pattern" and ident[-1].endswith(",5,1100")
    # Without the true pattern: the identified pattern over time, and exit 0.
    _write_csv(log, res.t[::4], {n: v[::4] for n, v in measured(sc, res).items()})
    assert main(["diagnose", str(log), "--monitor", "memory", "--out", str(tmp_path / "e")]) == 0
    out = capsys.readouterr().out
    assert "the true pattern is not in the log" in out and "0111 at" in out


def _refusal(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("linkedftc diagnose: error: "), err
    return err[0]


def test_logs_that_cannot_be_diagnosed_are_refused_with_one_line(fast_run, tmp_path, capsys):
    sc, res, folder = fast_run
    cols = {n: v[::100] for n, v in measured(sc, res).items()}
    t, out = res.t[::100], str(tmp_path / "d")
    missing = _write_csv(tmp_path / "m.csv", t, cols, header="t,x,y,theta2,theta1,v2,omega1,u_1r,u_1l,u_2r,tau_2l")
    assert "no column u_2l" in _refusal(capsys, ["diagnose", str(missing), "--out", out])
    t2 = t.copy()
    t2[5], t2[6] = t2[6], t2[5]
    assert "not increasing (unsorted) at sample 6" in _refusal(
        capsys, ["diagnose", str(_write_csv(tmp_path / "u.csv", t2, cols)), "--out", out])
    t3 = t.copy()
    t3[7] = t3[6]
    assert "duplicated at sample 7" in _refusal(
        capsys, ["diagnose", str(_write_csv(tmp_path / "d.csv", t3, cols)), "--out", out])
    deg = _write_csv(tmp_path / "deg.csv", t, cols,
                     header="t [s],x [m],y [m],theta2 [deg],theta1,v2,omega1,u_1r,u_1l,u_2r,u_2l")
    assert "theta2 is in [deg] but model 'nominal' takes theta2 in [rad]" in _refusal(
        capsys, ["diagnose", str(deg), "--out", out])
    six = _write_csv(tmp_path / "w.csv", t, cols)
    text = six.read_text().splitlines()
    six.write_text("\n".join([text[0] + ",u_3r,u_3l"] + [r + ",0,0" for r in text[1:]]) + "\n")
    assert "the log has 6 wheel(s)" in _refusal(capsys, ["diagnose", str(six), "--out", out])
    assert "is a run of model 'nominal', not 'chain-3'" in _refusal(
        capsys, ["diagnose", str(folder), "--model", "chain-3", "--out", out])
    assert "does not exist" in _refusal(capsys, ["diagnose", str(tmp_path / "nope.csv"), "--out", out])
    (tmp_path / "e.csv").write_text("")
    assert "empty" in _refusal(capsys, ["diagnose", str(tmp_path / "e.csv"), "--out", out])
    bad = _write_csv(tmp_path / "b.csv", t, cols)
    text = bad.read_text().splitlines()
    text[4] = text[4].replace(",", ",oops", 1)
    bad.write_text("\n".join(text) + "\n")
    assert "line 5 is not a row of numbers" in _refusal(capsys, ["diagnose", str(bad), "--out", out])
    assert "TOPIC=SECONDS" in _refusal(capsys, ["diagnose", str(six), "--offset", "/robot1/odom", "--out", out])
    assert not (tmp_path / "d").exists()  # nothing half-written


def test_a_run_without_commanded_torques_is_refused(tmp_path, capsys):
    sc = linkedftc.load_scenario("paper-noise-free").with_overrides({"duration": 1.0})
    linkedftc.simulate(sc, progress=False).save(tmp_path / "run", plots=False)
    line = _refusal(capsys, ["diagnose", str(tmp_path / "run"), "--out", str(tmp_path / "d")])
    assert "did not log the commanded torques" in line and "--bag" in line


@pytest.mark.slow
@pytest.mark.parametrize("name", ["chain-3", "circle", "offset-hitch"])
def test_other_models_from_their_run_folders(name, tmp_path):
    """Three robots (flat law), the friction model on the circle, the offset hitch (the
    instantaneous monitor, tens of thousands of switches): from the run folder (logged at dt, with
    the commands), the offline monitor holds the true law when the loop did, to 10 ms."""
    sc = linkedftc.load_scenario(name)
    sc = sc.with_overrides({"logging.commanded": True, "logging.interval": sc.dt})
    res = linkedftc.simulate(sc, progress=False)
    res.save(tmp_path / "run", plots=False)
    s = diagnose(read_recording(tmp_path / "run", sc.model, [b.label for b in sc.bank]), sc).summary()
    for w, o in zip(s["windows"], own_delays(res), strict=True):
        if o is not None:
            assert w["time_to_hold_true_law"] == pytest.approx(o, abs=0.01), (s["windows"], own_delays(res))
    assert abs(s["switches"] - len(res.events)) <= max(2, len(res.events) // 1000)


def test_a_measurement_the_model_cannot_take_is_one_line():
    t = np.arange(50) * 1e-3
    cols = {**{n: np.zeros(50) for n in Q + ETA}, **{n: np.full(50, 1e300) for n in U}}
    with pytest.raises(UsageError, match="became non-finite at sample 0 .* check the units"):
        diagnose(recording(t, cols, ["1111"] * 50), _scenario())
