"""Messages through Python's :mod:`logging`: the ``dolfinx_leuko`` logger.

The library only logs (on the first rank of the communicator a scene runs on); the command
line (:func:`configure`) prints the messages as ``leuko: ...`` lines on stdout: warnings and
errors with ``-q``, the run's progress by default, solver details (step cuts, Newton
failures) with ``-v``. A script that wants the same lines calls :func:`configure` or
``logging.basicConfig(level="INFO")``.
"""

from __future__ import annotations

import logging
import sys

logger = logging.getLogger("dolfinx_leuko")
LEVELS = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}


def configure(verbosity: int = 0) -> None:
    """``leuko: message`` lines on stdout; ``verbosity`` −1 (-q), 0 or 1 (-v)."""
    level = LEVELS[max(-1, min(1, verbosity))]
    for h in list(logger.handlers):
        if getattr(h, "_leuko", False):
            logger.removeHandler(h)
    handler = logging.StreamHandler(sys.stdout)
    handler._leuko = True
    handler.setFormatter(logging.Formatter("leuko: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False


def progress_wanted() -> bool:
    """Whether progress is shown (not with ``-q``)."""
    return logger.isEnabledFor(logging.INFO)
