"""Fixtures for the highway tests; the helpers live in highway_terminal (a unique module
name, so test files never import ``conftest``, which other test folders also define)."""

from highway_terminal import terminal  # noqa: F401  (a fixture)
