"""A single-valued option given twice is refused in one line (exit 2), for every subcommand:
argparse would silently keep the last (``simulate paper --dt 1e-3 --dt 2e-3``).  Options meant
to repeat (``--set``, append actions) stay allowed."""

from __future__ import annotations

import argparse

import pytest

from linkedftc.cli import COMMANDS, build_parser, main
from linkedftc.commands.parsing import OnceParser
from linkedftc.errors import UsageError


def _commands(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()):
    """(the words naming a (sub)command, its parser) for every command below ``parser``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*words, name), sub
                yield from _commands(sub, (*words, name))


def _value(action: argparse.Action) -> list[str]:
    """A value that ``action`` takes (none for a flag)."""
    if action.nargs == 0:
        return []
    if action.choices:
        return [str(next(iter(action.choices)))]
    for text in ("1", "1280x720", "a=1", "x"):  # the first that the option's type takes
        try:
            (action.type or str)(text)
            return [text]
        except Exception:  # noqa: BLE001, S112  # argparse's type functions raise what they like
            continue
    raise AssertionError(f"no value found for {action.option_strings}")


#: argparse's own single-valued actions (each must have been replaced by its refusing subclass).
PLAIN = (argparse._StoreAction, argparse._StoreConstAction, argparse._StoreTrueAction, argparse._StoreFalseAction)
PARSER = build_parser()
SINGLE = [(words, action) for words, sub in _commands(PARSER) for action in sub._actions
          if action.option_strings and type(action).__name__.startswith("Once")]


def test_every_parser_checks_its_single_valued_options():
    parsers = list(_commands(PARSER))
    assert all(isinstance(sub, OnceParser) for _, sub in parsers)
    unchecked = [(words, a.option_strings) for words, sub in parsers for a in sub._actions
                 if a.option_strings and type(a) in PLAIN]
    assert unchecked == []
    with_options = {words[0] for words, sub in parsers
                    if any(a.option_strings and a.nargs != argparse.PARSER and a.dest != "help" for a in sub._actions)}
    assert {words[0] for words, _ in SINGLE} == with_options and len(with_options) >= len(COMMANDS) - 2


@pytest.mark.parametrize(("words", "action"), SINGLE, ids=[f"{' '.join(w)} {a.option_strings[-1]}" for w, a in SINGLE])
def test_a_single_valued_option_given_twice_is_refused(words, action):
    option = action.option_strings[-1]
    with pytest.raises(UsageError) as err:
        build_parser().parse_args([*words, option, *_value(action), option, *_value(action)])
    assert str(err.value).startswith(f"{option} given twice") and "\n" not in str(err.value)


def test_simulate_with_dt_twice_exits_2_in_one_line_and_writes_nothing(capsys, tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "paper", "--dt", "1e-3", "--dt", "2e-3", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("linkedftc simulate: error: --dt given twice"), err
    assert "give it once" in err[0] and not out.exists()


def test_an_option_of_two_names_is_named_both_ways():
    parser = OnceParser(prog="demo")
    parser.add_argument("-o", "--out")
    parser.add_argument("--level", action="count", default=0)  # counted: meant to repeat
    with pytest.raises(UsageError, match=r"^--out \(also given as -o\) given twice"):
        parser.parse_args(["-o", "a", "--out", "b"])
    assert parser.parse_args(["--level", "--level", "-o", "a"]).level == 2


def test_options_meant_to_repeat_still_repeat():
    args = build_parser().parse_args(["simulate", "paper", "--set", "gains.k4=3", "--set", "gains.k1=2"])
    assert args.set == ["gains.k4=3", "gains.k1=2"] and not hasattr(args, "_options_given")
    args = build_parser().parse_args(["export", "controller", "paper", "--out", "c", "--set", "a=1", "--set", "b=2"])
    assert args.set == ["a=1", "b=2"] and not hasattr(args, "_options_given")
    assert build_parser().parse_args(["simulate", "paper", "--dt", "1e-3"]).dt == pytest.approx(1e-3)
