"""Model descriptions as TOML files (derivation/description/reader.py): the shipped models are such files,
a mistake in one is one line naming the file, the field and the fix (issue 17 item 5), it breaks only
its own model, and a user's file derives with ``linkedftc derive --description FILE --out DIR``.

Every refusal here is checked through the command line (in-process): exit 2, one line on stderr
that names the file and the field, nothing written.  Deriving takes seconds per model, so only the
single robot is derived in the default run; the three-robot chain with hinge offsets is slow.
"""

from __future__ import annotations

import json
import os
import threading
import tomllib
from pathlib import Path

import pytest

from linkedftc.cli import main
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.description import reader as desc
from linkedftc.derivation.description.chain import ChainModel, Link

ROOT = Path(__file__).resolve().parents[1]


def one_line(capsys, prefix: str = "linkedftc derive: error: ") -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(prefix) and "Traceback" not in err[0], err[0]
    return err[0]


def refuse(tmp_path: Path, capsys, text: str, *more: str, command: str = "derive") -> str:
    """Derive the description ``text``: exit 2, one line naming the file; nothing written."""
    path = tmp_path / "mine.toml"
    path.write_text(text)
    out = tmp_path / "gen"
    args = [command, "--description", str(path)] + (["--out", str(out)] if command == "derive" else [])
    assert main([*args, *more]) == 2
    line = one_line(capsys, f"linkedftc {command}: error: ")
    assert f"model {path}" in line, line
    assert not out.exists() and not list(tmp_path.glob(".*derive-*"))
    assert "mine" not in mdl.MODELS
    return line


# --- the shipped models are files ---------------------------------------------------------------
def test_every_shipped_model_is_a_description_file():
    assert set(mdl.shipped_files()) == set(mdl.MODELS) - {n for n in mdl.MODELS if mdl.SOURCES[n].startswith("-")}
    assert not mdl.BROKEN
    assert list(mdl.MODELS)[0] == "nominal"


def test_the_files_say_what_the_python_helpers_say():
    """The paper's robots and link, built by model.robot / PAPER_LINK, are the files' defaults."""
    assert mdl.MODELS["nominal"] == ChainModel("nominal", mdl.MODELS["nominal"].description,
                                               robots=(mdl.robot(1), mdl.robot(2)), links=(mdl.PAPER_LINK,))
    short = desc.read_description({"robots": 3, "description": mdl.MODELS["chain-3"].description}, "x",
                                  default_name="chain-3")
    assert short == mdl.MODELS["chain-3"]


def test_descriptions_are_package_data():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "models/*.toml" in tool["package-data"]["linkedftc.derivation"]


def test_a_uniform_chain_needs_no_file():
    assert mdl.uniform_chain(3) is mdl.MODELS["chain-3"] and mdl.uniform_chain(2) is mdl.MODELS["nominal"]
    five = mdl.uniform_chain(5)
    assert five.name == "chain-5" and five.n_robots == 5 and five.on_axle
    assert [p.name for p in five.declarations][-4:] == ["d1", "d2", "d3", "d4"]


# --- one line per mistake ------------------------------------------------------------------------
ROBOT = "[[robots]]\n"
CASES = {
    "misspelled key": (ROBOT + "mass = 40.0\n",
                       "[[robots]][1] unknown key 'mass' (did you mean 'm', the robot's mass?)"),
    "misspelled link key": ("robots = 2\n[[links]]\nlenght = 1.5\n",
                            "[[links]][1] unknown key 'lenght' (did you mean 'd', the link's length?)"),
    "misspelled top key": ("robot = 2\n", "unknown key 'robot' (did you mean 'robots'?)"),
    "wrong type": (ROBOT + 'm = "heavy"\n', "[[robots]][1] m = 'heavy': must be a number, not str"),
    "not positive": (ROBOT + "b = -0.1\n", "[[robots]][1] b = -0.1: must be > 0 (positive m); e.g. b = 0.75"),
    "zero length": ("robots = 2\n[[links]]\nd = 0.0\n", "[[links]][1] d = 0.0: must be > 0"),
    "not finite": (ROBOT + "m = inf\n", "m = inf: must be finite"),
    "out of scale": ("robots = 2\n[[links]]\nd = 1e-300\n", "d = 1e-300: |d| must lie in [1e-06, 1e+06] m"),
    "out of scale too": (ROBOT + "m = { default = 1e9 }\n", "default = 1000000000.0: |default| must lie in"),
    "missing robots": ('description = "x"\n', "robots: missing; add robots = [[robots]] tables"),
    "no robot": ("robots = 0\n", "robots = 0: a chain needs at least one robot"),
    "empty robots": ("robots = []\n", "robots = []: is empty"),
    "too long": ("robots = 11\n", "robots = 11: at most 10 robots"),
    "too many tables": ("[[robots]]\n" * 11, "robots: 11 robots; at most 10 robots"),
    "enormous": ("robots = 100000000000\n", "robots = 100000000000: at most 10 robots"),
    "robot not a table": ("robots = [1, 2]\n", "[[robots]][1] must be a table of key = value pairs"),
    "links do not match": ("robots = 3\n[[links]]\nd = 1.0\n", "3 robots need 2 links, got 1 [[links]]"),
    "bound not admitted": (ROBOT + 'b = { default = 0.5, bound = "real" }\n', "bound = 'real': a b admits bound"),
    "wrong unit": (ROBOT + 'r = { default = 15.0, unit = "cm" }\n', "unit = 'cm': r is in m"),
    "bad name": (ROBOT + 'm = { default = 3.0, name = "2m" }\n', "name = '2m': must be an identifier"),
    "name used twice": ("[[robots]]\nm = { default = 3.0, name = \"a1\" }\n",
                        "the name 'a1' is used by robots[1].a and by robots[1].m"),
    "name of a coordinate": ("[[robots]]\nm = { default = 3.0, name = \"theta7\" }\n", "collides with a coordinate"),
    "unknown parameter key": (ROBOT + "m = { default = 3.0, units = \"kg\" }\n",
                              "[[robots]][1] m unknown key 'units' (did you mean 'unit'?)"),
    "both frictions": (ROBOT + "friction = 0.1\nfriction_r = 0.1\n", "give friction (both wheels) or friction_r"),
    "toml syntax": ("robots = [\n", "not valid TOML"),
    "links not tables": ("robots = 2\nlinks = 3\n", "links = 3: must be [[links]] tables"),
}


@pytest.mark.parametrize("case", CASES)
def test_a_mistake_is_one_line(tmp_path, capsys, case):
    text, want = CASES[case]
    assert want in refuse(tmp_path, capsys, text)


def test_verify_refuses_the_same_way(tmp_path, capsys):
    line = refuse(tmp_path, capsys, ROBOT + "Im = -1\n", command="verify")
    assert "[[robots]][1] Im = -1: must be > 0" in line


def test_a_shipped_name_is_not_taken(tmp_path, capsys):
    line = refuse(tmp_path, capsys, 'name = "friction"\nrobots = 1\n')
    assert "name 'friction' is taken by derivation/models/friction.toml" in line and "my-friction" in line


def test_not_utf8(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_bytes(b"robots = 1\n# \xff\xfe\n")
    assert main(["derive", "--description", str(path), "--out", str(tmp_path / "gen")]) == 2
    assert "not UTF-8" in one_line(capsys)


# --- files that are not descriptions: checked before reading --------------------------------------
def test_a_fifo_does_not_block(tmp_path, capsys):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    result = {}
    worker = threading.Thread(target=lambda: result.setdefault("rc", main(
        ["derive", "--description", str(fifo), "--out", str(tmp_path / "gen")])), daemon=True)
    worker.start()
    worker.join(10)
    assert not worker.is_alive(), "reading a FIFO blocked"
    assert result["rc"] == 2 and "not a regular file" in one_line(capsys)


@pytest.mark.parametrize("path", ["/dev/zero", "missing.toml", "."])
def test_devices_missing_files_and_folders_are_refused(tmp_path, capsys, monkeypatch, path):
    monkeypatch.chdir(tmp_path)
    assert main(["derive", "--description", path, "--out", str(tmp_path / "gen")]) == 2
    line = one_line(capsys)
    assert any(why in line for why in ("not a regular file", "no such file", "is a folder")), line
    assert not (tmp_path / "gen").exists()


def test_a_file_too_large_is_not_read(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(desc.MAX_BYTES + 1)
    assert main(["derive", "--description", str(big), "--out", str(tmp_path / "gen")]) == 2
    assert f"more than a model description's {desc.MAX_BYTES} bytes" in one_line(capsys)


@pytest.mark.parametrize("n, want", [("0", "at least one robot"), ("11", "at most 10 robots"),
                                     ("two", "must be a whole number")])
def test_chain_lengths_out_of_range(tmp_path, capsys, n, want):
    assert main(["derive", "--chain", n, "--out", str(tmp_path / "gen")]) == 2
    assert want in one_line(capsys)
    assert not (tmp_path / "gen").exists()


# --- a broken file breaks only its own model -----------------------------------------------------
def test_a_broken_shipped_file_breaks_only_its_model(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "models"
    folder.mkdir()
    for name in ("nominal", "single"):
        (folder / f"{name}.toml").write_text(mdl.shipped_files()[name].read_text())
    (folder / "friction.toml").write_text("robots = 2\n[[robots]]\n")
    monkeypatch.setattr(mdl, "MODELS_FOLDER", folder)
    models, broken = mdl._load_shipped()
    assert set(models) == {"nominal", "single"} and set(broken) == {"friction"}
    assert broken["friction"].startswith("model derivation/models/friction.toml: ")
    assert len(broken["friction"].splitlines()) == 1
    monkeypatch.setattr(mdl, "BROKEN", broken)
    monkeypatch.delitem(mdl.MODELS, "friction")
    for command in (["derive", "--model", "friction", "--out", str(tmp_path / "gen")],
                    ["verify", "--model", "friction"]):
        assert main(command) == 2
        assert one_line(capsys, f"linkedftc {command[0]}: error: ") == \
            f"linkedftc {command[0]}: error: {broken['friction']}"
    assert main(["verify", "--model", "frictoin"]) == 2
    assert "did you mean 'friction'" in one_line(capsys, "linkedftc verify: error: ")


# --- a user's description derives ------------------------------------------------------------------
def test_a_users_description_derives_into_its_own_folder(tmp_path, capsys):
    """One robot (derived in a few seconds), heavier than the paper's, with per-wheel friction."""
    path = tmp_path / "heavy-one.toml"
    path.write_text('description = "a heavy robot"\n[[robots]]\nm = 45.0\nfriction_r = 0.01\n'
                    'Im = { default = 20.0, description = "its inertia" }\n')
    out = tmp_path / "gen"
    try:
        assert main(["derive", "--description", str(path), "--out", str(out)]) == 0
    finally:
        mdl.MODELS.pop("heavy-one", None)
        mdl.SOURCES.pop("heavy-one", None)
    manifest = json.loads((out / "heavy-one" / "manifest.json").read_text())
    info = {p["name"]: p for p in manifest["parameter_info"]}
    assert info["m1"]["default"] == 45.0 and info["Im1"]["description"] == "its inertia"
    assert info["c_1r"]["unit"] == "N m s/rad" and "c_1l" not in info
    assert manifest["description"] == "a heavy robot" and manifest["chain"]["robots"] == 1
    assert sorted(p.name for p in out.iterdir()) == ["heavy-one"]  # the shipped models are not rewritten
    capsys.readouterr()


def test_links_may_be_left_out_and_offsets_given(tmp_path):
    model = desc.read_description({"robots": 3, "links": [{"e": 0.15}, {"e": -0.1, "mass": 2.0}]}, "t.toml",
                                  default_name="t")
    assert [lk.d.default for lk in model.links] == [1.7, 1.7]
    assert [lk.e.name for lk in model.links] == ["e1", "e2"] and model.links[1].mass.name == "m_L2"
    assert model.links[1].inertia is None and isinstance(model.links[0], Link)


def test_models_names_the_folder_not_read(tmp_path, monkeypatch, capsys):
    """With $LINKEDFTC_GENERATED holding one model, the shipped ones are listed as not read, with the fix."""
    import shutil

    from linkedftc.model import generated as gen

    shutil.copytree(gen.DEFAULT_FOLDER / "single", tmp_path / "single")
    monkeypatch.setenv("LINKEDFTC_GENERATED", str(tmp_path))
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "\nsingle  (1 robots" in out
    last = out.strip().splitlines()[-1]
    assert last.startswith("not read while $LINKEDFTC_GENERATED is set") and "nominal" in last
    assert "unset LINKEDFTC_GENERATED" in last
