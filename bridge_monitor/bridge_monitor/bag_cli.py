"""Command-line behaviour shared by the bag commands (record, play, info, report).

A usage mistake is one line on stderr and exit code 2, as for a bad bag.
"""

from __future__ import annotations

import argparse
from typing import NoReturn


class ArgumentParser(argparse.ArgumentParser):
    """argparse for the bag commands: a usage mistake is one line on stderr, exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
