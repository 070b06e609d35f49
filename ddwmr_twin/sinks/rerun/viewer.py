"""Live Rerun viewers: ``--connect`` URLs, the reachability probe, ``--spawn``."""

from __future__ import annotations

from ddwmr_twin.errors import OutputError, TwinError
from ddwmr_twin.sinks.rerun.style import (
    APPLICATION_ID,
)

__all__ = ["DEFAULT_VIEWER_URL", "ViewerConnectionError", "viewer_url", "viewer_urls"]


DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
"""gRPC URL of a local viewer on Rerun's default port (``--connect`` without a URL)."""

class ViewerConnectionError(TwinError):
    """A live Rerun viewer (``--spawn`` / ``--connect``) could not be reached.

    A recording file asked for in the same call has been written completely before this is
    raised.
    """

_GRPC_SCHEMES = {"rerun": 443, "rerun+http": 80, "rerun+https": 443}

def viewer_url(connect: str) -> str:
    """The gRPC URL of a viewer to stream to, from a ``--connect`` value.

    ``""`` means the local viewer on Rerun's default port; a bare port number ``P`` means
    ``rerun+http://127.0.0.1:P/proxy``; anything else must be a Rerun gRPC URL
    (``rerun+http://HOST:PORT/proxy``, or ``rerun://`` / ``rerun+https://``). No rerun import.

    Raises:
        OutputError: the value is not such a URL (checkable before a run).
    """
    text = connect.strip()
    if not text:
        return DEFAULT_VIEWER_URL
    if text.isdigit():
        port = int(text)
        if not 0 < port < 65536:
            raise OutputError(f"--connect {connect!r}: a port must be in 1..65535")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError as exc:
        raise OutputError(f"--connect {connect!r} is not a URL: {exc}") from None
    del port
    if parts.scheme not in _GRPC_SCHEMES or not parts.hostname or parts.path != "/proxy":
        raise OutputError(f"--connect {connect!r} is not a Rerun gRPC URL; expected "
                          "rerun+http://HOST:PORT/proxy (or rerun://, rerun+https://) "
                          "or a port number")
    return text

def _reachable(url: str, timeout_s: float = 2.0) -> bool:
    """Whether something accepts TCP connections at the host and port of ``url``."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    port = parts.port or _GRPC_SCHEMES.get(parts.scheme, 80)
    try:
        socket.create_connection((parts.hostname, port), timeout=timeout_s).close()
    except OSError:
        return False
    return True

def viewer_urls(*, spawn: bool, connect: str | None) -> tuple[list[str], list[str]]:
    """Start a viewer (``spawn``) and resolve ``connect`` (see :func:`viewer_url`); returns
    (the viewer URLs that answer, one problem line per URL that does not). Each address is
    probed first: a gRPC sink to nobody would hold the flush until its timeout.

    Raises:
        ViewerConnectionError: ``spawn`` could not start the viewer process.
    """

    import rerun as rr  # lazy: the CLI checks --connect (viewer_url) before a run, at start-up

    urls: list[str] = [viewer_url(connect)] if connect is not None else []
    if spawn:
        try:
            rr.RecordingStream(APPLICATION_ID).spawn(connect=False)
        except Exception as exc:  # the viewer binary may be missing or fail to start
            raise ViewerConnectionError(f"--spawn: could not start the Rerun viewer: {exc}") \
                from None
        if DEFAULT_VIEWER_URL not in urls:
            urls.insert(0, DEFAULT_VIEWER_URL)
    live = [u for u in urls if _reachable(u)]
    return live, [f"no Rerun viewer answers at {u}" for u in urls if u not in live]
