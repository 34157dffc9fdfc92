import os
import sys

try:  # a current folder that was deleted: one line, before any library looks for its files there
    os.getcwd()
except OSError:
    sys.stderr.write("error: the current folder no longer exists (deleted or moved away): cd into a folder that "
                     "exists and run the command again\n")
    raise SystemExit(2)

from .cli import main  # noqa: E402

raise SystemExit(main())
