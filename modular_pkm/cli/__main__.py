"""``python -m modular_pkm.cli``: the same as the ``modular-pkm`` command."""
from modular_pkm.cli.app import main

main()
