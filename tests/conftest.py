"""Shared pytest setup. Sub-folders keep their own fixtures in their own conftest.py."""

import pathlib

REPO = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = REPO / "config" / "ed7220c.toml"
