"""``python -m cbkit.cli``: the ``cbkit`` command."""

from cbkit.cli import console

console()
