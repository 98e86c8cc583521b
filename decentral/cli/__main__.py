"""``python -m decentral.cli``: the ``decentral`` command."""

from decentral.cli import main

main()
