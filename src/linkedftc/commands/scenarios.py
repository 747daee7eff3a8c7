"""List the shipped scenarios (use a name with `linkedftc simulate NAME`)."""

from __future__ import annotations

import argparse

from ..scenarios.scenario import SCENARIO_DIR, shipped_scenarios

HELP = "list the shipped scenarios"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """``linkedftc scenarios`` takes no argument."""
    pass


def run(args: argparse.Namespace) -> int:
    """``linkedftc scenarios``: print the shipped scenarios with their descriptions; the exit code."""
    items = shipped_scenarios()
    width = max(map(len, items))
    for name, desc in items.items():
        print(f"{name:<{width}}  {desc}")
    print(f"\n(files in {SCENARIO_DIR}; copy one to start your own)")
    return 0
