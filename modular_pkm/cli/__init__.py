"""The ``modular-pkm`` command line: it parses arguments, calls the API and prints; no math here."""
from modular_pkm.cli.app import main

__all__ = ["main"]
