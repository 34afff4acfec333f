"""The one way the plugin's HTTP endpoints answer an error.

Every error is ``{"error": message}`` with its HTTP status (400 bad input, 403,
404, 409, 500 when a worker job fails on its own account, 503 while OctoPrint
shuts down).  :func:`api_error` raises it through :func:`flask.abort`, whose
description OctoPrint's API error handler turns into exactly that body, on the
SimpleApi, the plugin's blueprint and the API's ``before_request`` hooks alike;
so a check deep in a helper refuses the request as a handler's own check does.
"""

from __future__ import annotations

from typing import NoReturn

import flask
from flask_babel import gettext

from .worker import WorkerCancelled

__all__ = ["api_error", "worker_error"]


def api_error(code: int, message: str) -> NoReturn:
    """Answer the request with ``{"error": message}`` and HTTP status ``code`` (raises)."""
    flask.abort(code, description=message)


def worker_error(exc: Exception) -> NoReturn:
    """Answer a worker job that did not finish: 400 when the input was at fault, else 500.

    A cancelled job here means OctoPrint is shutting down (503).
    """
    if isinstance(exc, WorkerCancelled):
        api_error(503, gettext("OctoPrint is shutting down."))
    api_error(500 if getattr(exc, "internal", True) else 400, str(exc))
