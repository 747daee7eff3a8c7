"""Scenarios: the shipped ``*.toml`` files of this folder, read strictly into typed data
(:mod:`.scenario`, one dataclass per table in :mod:`.sections`, the strict table reader
:mod:`.tables`), and dotted-key overrides (:mod:`.overrides`)."""
