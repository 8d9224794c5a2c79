"""What the scripts share: an argument parser whose errors are one line, and the exit path for a user's mistake."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable


class Parser(argparse.ArgumentParser):
    """argparse, but a bad argument prints one line (no usage block) and exits with status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def run_main(main: Callable[[], int], prog: str) -> None:
    """Run a script's ``main``; a user's mistake (ValueError, FileNotFoundError) becomes one line and status 2."""
    try:
        sys.exit(main())
    except (ValueError, FileNotFoundError) as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        sys.exit(2)
