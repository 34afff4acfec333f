"""``python -m octoprint_impression``: the command-line interface."""

import signal

from .cli import main


def _terminated(signum: int, frame: object) -> None:
    # As Ctrl-C: the conversion unwinds, and a file being written is removed.
    raise KeyboardInterrupt


signal.signal(signal.SIGTERM, _terminated)
raise SystemExit(main())
