"""Shared test helpers (importable as ``helpers.*``: tests/ is on sys.path via
tests/conftest.py)."""
