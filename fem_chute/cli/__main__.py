"""``python -m fem_chute.cli``: the ``fem-chute`` command."""

import sys

from . import main

sys.exit(main())
