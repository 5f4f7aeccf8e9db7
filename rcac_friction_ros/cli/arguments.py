"""Argument parsing shared by the console scripts: usage errors in one line."""

from __future__ import annotations

import argparse

EXIT_USAGE = 2


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit status 2:
    ``prog: error: <what> (see --help)``."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f'{self.prog}: error: {message} (see --help)\n')
