"""Stream URLs: which the server accepts, and how they may be shown.

Standard library only: the API, the worker and ``simt process`` all import it.
"""

from __future__ import annotations

import re

#: stream sources a worker may open for the API (never files, pipes or FFmpeg pseudo-protocols)
STREAM_SCHEMES = ("rtsp", "rtsps", "rtmp", "rtmps", "srt", "tcp", "udp", "rtp", "http", "https")

_CREDENTIALS = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*://)[^/@]*@")


def public_url(url: str) -> str:
    """``url`` without its user and password (what outputs, logs and messages may show)."""
    return _CREDENTIALS.sub(r"\1", url)
