"""Fixtures of the initialization tests: a private module cache and the command line (tests/cli_fixtures)."""
from tests.cli_fixtures import _private_cache, cli  # noqa: F401
