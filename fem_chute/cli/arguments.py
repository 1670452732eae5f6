"""The command line's argument parser: argparse with two changes that ``fem_chute.cli`` relies on."""

from __future__ import annotations

import argparse
import re
import sys

from ..errors import InvalidInputError


class Parser(argparse.ArgumentParser):
    """argparse, with a negative number in any float notation (``--beta -1e-3``, ``-inf``) read as a
    value, not as an option (argparse before Python 3.13 knows only -1 and -0.5), and a usage error
    raised as InvalidInputError (after the usage line), so that ``main`` reports it as every other
    invalid input."""

    NEGATIVE_NUMBER = re.compile(r"^-((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self.NEGATIVE_NUMBER

    def error(self, message):
        self.print_usage(sys.stderr)
        raise InvalidInputError(f"{self.prog}: {message}")
