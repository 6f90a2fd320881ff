"""``python -m sea_tune.cli``: the same as the ``sea-tune`` script."""

import sys

from .main import console

sys.exit(console())
