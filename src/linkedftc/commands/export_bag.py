"""Write a run folder of ``linkedftc simulate`` as a ROS 2 bag (rosbag2, MCAP storage).

The bag (a folder: metadata.yaml and one .mcap file) goes to RUN_DIR/bag unless --out says
otherwise; topics, message types and frames are listed in the README ("ROS 2 bags and offline
diagnosis").  A run that did not log the commanded torques (``simulate --bag`` or
``--set logging.commanded=true`` do) gives a bag without the /robotN/joint_commands topics,
which ``linkedftc diagnose`` then refuses.  Needs the ``ros`` extra (rosbags).
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "write a run folder as a ROS 2 bag (MCAP)"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder that `linkedftc simulate` wrote")
    p.add_argument("--out", type=Path, metavar="BAG", help="the bag folder to write (default RUN_DIR/bag)")
    p.add_argument("--force", action="store_true", help="replace BAG if it exists")


def run(args: argparse.Namespace) -> int:
    from ..logs.bag_writer import export_bag, rosbags_modules

    rosbags_modules()
    path = export_bag(args.run_dir, args.out, force=args.force)
    print(f"wrote {path}")
    return 0
