"""The errors of the Lucent client: the server's answers, an unreachable server, and local file problems."""
from __future__ import annotations

from typing import List, Optional

__all__ = ["LucentError", "ServerUnreachable", "AssetError"]


class LucentError(Exception):
    """An error answer of lucentd: the HTTP status and the server's envelope.

    The envelope is ``{"error": {"code", "message", "pointer"?, "missing"?}}`` (docs/api.md, *Errors*).

    Attributes:
        status: the HTTP status (0 for :class:`ServerUnreachable`).
        code: the envelope's machine-readable code, e.g. ``"invalid_scene"``, ``"missing_assets"``.
        message: the envelope's human-readable message.
        pointer: the JSON pointer of the offending value (422, 413), or None.
        missing: the file names whose blobs the server lacks (424 ``missing_assets``), else an empty list.
        retry_after: the ``Retry-After`` header in seconds (429, 503), or None.
    """

    def __init__(self, status: int, code: Optional[str], message: Optional[str], pointer: Optional[str] = None,
                 retry_after: Optional[str] = None, missing: Optional[List[str]] = None) -> None:
        where = f" at {pointer}" if pointer else ""
        super().__init__(f"HTTP {status} {code}: {message}{where}")
        self.status = status
        self.code = code
        self.message = message
        self.pointer = pointer
        self.missing: List[str] = list(missing or [])
        self.retry_after: Optional[float] = None
        if retry_after is not None:
            try:
                self.retry_after = float(retry_after)
            except ValueError:
                self.retry_after = None


class ServerUnreachable(LucentError):
    """No answer at all: connection refused, unknown host, timeout. ``status`` is 0, ``code`` "unreachable"."""

    def __init__(self, server: str, reason: str) -> None:
        super().__init__(0, "unreachable", f"cannot reach the Lucent server at {server}: {reason}")
        self.server = server
        self.reason = reason

    def __str__(self) -> str:
        return str(self.message)


class AssetError(ValueError):
    """A file the scene references that cannot be sent: missing, outside the root folder, or a URI scheme
    the server does not resolve. ``pointer`` names where the reference is (a JSON pointer into the scene,
    followed by the file chain for a dependency, e.g. ``/shapes/0/file -> car.gltf: buffers/0``)."""

    def __init__(self, pointer: str, message: str) -> None:
        super().__init__(f"{pointer}: {message}" if pointer else message)
        self.pointer = pointer
        self.message = message
