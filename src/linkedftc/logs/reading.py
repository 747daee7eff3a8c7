"""A log of any kind as a :class:`~.recording.Recording`: a run folder, a ROS 2 bag or a CSV."""

from __future__ import annotations

from pathlib import Path

from ..errors import UsageError
from .bag_reader import read_bag
from .recording import Recording, read_csv, read_run_folder


def read_recording(path: Path, model: str, bank: list[str], bag_options=None) -> Recording:
    """The log at ``path``: a run folder, a bag (a folder with metadata.yaml, or an .mcap file) or a CSV."""
    path = Path(path)
    if not path.exists():
        raise UsageError(f"{path} does not exist; give a bag, a CSV or a run folder")
    if path.is_dir() and (path / "summary.json").is_file():
        return read_run_folder(path, model)
    if (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix == ".mcap":
        return read_bag(path, model, bag_options)
    if path.is_file():
        return read_csv(path, model, bank)
    raise UsageError(f"{path} is a folder but neither a run folder (summary.json) nor a bag (metadata.yaml)")
