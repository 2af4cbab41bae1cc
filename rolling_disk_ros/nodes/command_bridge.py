"""Placeholder for the command bridge, which arrives with issue 4."""

import sys
from typing import List, Optional


def main(args: Optional[List[str]] = None) -> int:
    """Say that the bridge is not there yet and return 1."""
    print('command_bridge: not implemented yet; the command bridge arrives with issue 4',
          file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
