"""The REST client: one :class:`Client` per server (docs/api.md describes every route it calls)."""
from __future__ import annotations

import http.client
import json
import os
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path
from typing import (Any, BinaryIO, Callable, Dict, Iterable, Iterator, List, Mapping, NamedTuple, Optional,
                    Tuple, Union)

from .assets import find_assets, sha256_file
from .errors import LucentError, ServerUnreachable

__all__ = ["Client", "Event", "Upload", "FINAL_EVENTS", "DEFAULT_SERVER"]

DEFAULT_SERVER = "http://127.0.0.1:8080"
FINAL_EVENTS = ("done", "failed", "cancelled")
# POST /v1/blobs/missing takes at most this many digests per request.
_MISSING_BATCH = 10000

Scene = Union[Mapping[str, Any], str, bytes, "os.PathLike[str]"]
ProgressFn = Callable[[int, int], None]


class Event(NamedTuple):
    """One server-sent event of a job: ``name`` is ``progress``, ``image``, ``done``, ``failed`` or
    ``cancelled``; ``data`` its JSON document. Unpacks as ``(name, data)``."""

    name: str
    data: Dict[str, Any]


class Upload(NamedTuple):
    """What :meth:`Client.upload` did: the manifest ``{name: "sha256:<hex>"}`` for the scene's ``assets``,
    and how many blobs and bytes were actually sent (0 when the server had them all)."""

    assets: Dict[str, str]
    blobs_sent: int
    bytes_sent: int


class _CountingReader:
    """A file read by http.client in blocks, reporting the bytes sent so far."""

    def __init__(self, f: BinaryIO, done: int, total: int, progress: Optional[ProgressFn]) -> None:
        self.f, self.done, self.total, self.progress = f, done, total, progress

    def read(self, n: int = -1) -> bytes:
        block = self.f.read(n)
        self.done += len(block)
        if self.progress and block:
            self.progress(self.done, self.total)
        return block


class Client:
    """A lucentd server.

    Args:
        server: the server's base URL; default the ``LUCENT_SERVER`` environment variable, else
            ``http://127.0.0.1:8080``.
        token: the bearer token when lucentd runs with ``--token-file``.
        timeout: seconds to wait for an answer (event streams wait at least 60 s between lines: the
            server sends a keepalive every 15 s).

    Every method raises :class:`LucentError` for an error answer (with the envelope's code, message,
    pointer and missing names) and :class:`ServerUnreachable` when nothing answers.

    Example::

        c = Client("http://127.0.0.1:8080")
        job = c.submit(Path("scenes/car/scene.json"))   # uploads the files the server lacks
        final = c.wait(job)                              # Event("done", {...})
        c.save_image(job, "car.exr")
    """

    def __init__(self, server: Optional[str] = None, token: Optional[str] = None, timeout: float = 30.0) -> None:
        self.server = (server or os.environ.get("LUCENT_SERVER") or DEFAULT_SERVER).rstrip("/")
        self.token = token
        self.timeout = timeout
        # Digests of local files, keyed by (path, size, mtime): a second submit of an unchanged scene
        # hashes nothing.
        self._digests: Dict[Tuple[str, int, int], str] = {}

    # -- plumbing ---------------------------------------------------------------------------------
    def _headers(self, content_type: Optional[str]) -> Dict[str, str]:
        headers = {"Accept": "application/json"}
        if content_type:
            headers["Content-Type"] = content_type
        if self.token:
            headers["Authorization"] = "Bearer " + self.token
        return headers

    def _request(self, method: str, path: str, body: Any = None, content_type: Optional[str] = "application/json",
                 stream: bool = False, headers: Optional[Mapping[str, str]] = None):
        all_headers = self._headers(content_type if body is not None else None)
        all_headers.update(headers or {})
        req = urllib.request.Request(self.server + path, data=body, method=method, headers=all_headers)
        try:
            return urllib.request.urlopen(req, timeout=max(self.timeout, 60.0) if stream else self.timeout)
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                err = json.loads(raw)["error"]
                if not isinstance(err, dict):
                    raise TypeError
            except (ValueError, KeyError, TypeError):
                err = {"code": "http_error", "message": raw.decode("utf-8", "replace")[:200] or e.reason}
            raise LucentError(e.code, err.get("code"), err.get("message"), err.get("pointer"),
                              e.headers.get("Retry-After"), err.get("missing")) from None
        except urllib.error.URLError as e:
            raise ServerUnreachable(self.server, str(getattr(e, "reason", e))) from None
        except (socket.timeout, TimeoutError, ConnectionError) as e:
            raise ServerUnreachable(self.server, str(e) or type(e).__name__) from None

    def _json(self, method: str, path: str, body: Any = None) -> Any:
        with self._request(method, path, body) as r:
            return json.loads(r.read())

    @staticmethod
    def _encode(doc: Union[Mapping[str, Any], str, bytes]) -> bytes:
        if isinstance(doc, bytes):
            return doc
        if isinstance(doc, str):
            return doc.encode("utf-8")
        return json.dumps(doc).encode("utf-8")

    def _prepare(self, scene: Scene, root: Optional[Union[str, "os.PathLike[str]"]],
                 progress: Optional[ProgressFn]) -> bytes:
        """The document to send: a scene file is read (its folder is the default root); with a root, the
        files it references are uploaded and listed in its ``assets``."""
        if isinstance(scene, os.PathLike):
            path = Path(scene)
            if root is None:
                root = path.parent
            with open(path, "rb") as f:
                scene = f.read()
        if root is None:
            return self._encode(scene)  # type: ignore[arg-type]
        doc = json.loads(scene) if isinstance(scene, (str, bytes)) else dict(scene)
        if not isinstance(doc, dict):
            raise ValueError("a scene document is a JSON object")
        files = find_assets(doc, root)
        if files:
            uploaded = self.upload(files, progress=progress)
            merged = dict(doc.get("assets") or {})
            merged.update(uploaded.assets)
            doc["assets"] = merged
        return self._encode(doc)

    # -- health -------------------------------------------------------------------------------------
    def health(self) -> bool:
        """True when ``GET /healthz`` answers ``{"status": "ok"}``."""
        try:
            return self._json("GET", "/healthz").get("status") == "ok"
        except LucentError:
            return False

    # -- blobs ----------------------------------------------------------------------------------------
    def digest(self, path: Union[str, "os.PathLike[str]"]) -> str:
        """The SHA-256 of a local file (hex), cached while its size and modification time are unchanged."""
        st = os.stat(path)
        key = (os.path.realpath(path), st.st_size, st.st_mtime_ns)
        if key not in self._digests:
            self._digests[key] = sha256_file(path)
        return self._digests[key]

    def missing_blobs(self, digests: Iterable[str]) -> List[str]:
        """Which of these SHA-256 digests (hex) the server does not store (``POST /v1/blobs/missing``)."""
        wanted = list(dict.fromkeys(digests))
        missing: List[str] = []
        for i in range(0, len(wanted), _MISSING_BATCH):
            batch = {"blobs": wanted[i:i + _MISSING_BATCH]}
            missing += self._json("POST", "/v1/blobs/missing", self._encode(batch))["missing"]
        return missing

    def has_blob(self, digest: str) -> bool:
        """True when the server stores the blob (``HEAD /v1/blobs/{sha256}``)."""
        try:
            with self._request("HEAD", f"/v1/blobs/{digest}"):
                return True
        except LucentError as e:
            if e.status == 404:
                return False
            raise

    def put_blob(self, source: Union[str, "os.PathLike[str]", bytes], digest: Optional[str] = None,
                 progress: Optional[ProgressFn] = None, _done: int = 0, _total: int = 0) -> bool:
        """Uploads one blob (``PUT /v1/blobs/{sha256}``), streamed from a file or given as bytes.

        Returns True when the server stored it (201), False when it already had it (200). The server
        verifies the digest: a file that changed since it was hashed is ``422 digest_mismatch``.
        """
        if isinstance(source, bytes):
            import hashlib
            digest = digest or hashlib.sha256(source).hexdigest()
            size = len(source)
            body: Any = source
            f = None
        else:
            digest = digest or self.digest(source)
            size = os.path.getsize(source)
            f = open(source, "rb")
            body = _CountingReader(f, _done, _total or size, progress)
        try:
            with self._request("PUT", f"/v1/blobs/{digest}", body, content_type="application/octet-stream",
                               headers={"Content-Length": str(size)}) as r:
                r.read()
                return r.status == 201
        finally:
            if f:
                f.close()

    def upload(self, files: Mapping[str, Union[str, "os.PathLike[str]"]],
               progress: Optional[ProgressFn] = None) -> Upload:
        """Hashes ``{name: local path}``, asks the server which blobs it lacks and uploads only those.

        ``progress(sent_bytes, total_bytes)`` is called as the missing blobs stream out. Returns the
        manifest for the scene's ``assets`` and what was sent.
        """
        assets: Dict[str, str] = {}
        by_digest: Dict[str, Union[str, "os.PathLike[str]"]] = {}
        for name, path in files.items():
            d = self.digest(path)
            assets[name] = "sha256:" + d
            by_digest.setdefault(d, path)
        missing = self.missing_blobs(by_digest)
        total = sum(os.path.getsize(by_digest[d]) for d in missing)
        done = 0
        for d in missing:
            self.put_blob(by_digest[d], d, progress, _done=done, _total=total)
            done += os.path.getsize(by_digest[d])
        return Upload(assets, len(missing), total)

    # -- jobs -----------------------------------------------------------------------------------------
    def submit(self, scene: Scene, *, root: Optional[Union[str, "os.PathLike[str]"]] = None,
               priority: Optional[int] = None, progress: Optional[ProgressFn] = None) -> str:
        """Queues a scene; returns the job id once the server has stored the job.

        Args:
            scene: a scene document (dict, or JSON text / bytes), or the path (``pathlib.Path``) of a
                scene file, whose folder is then the default ``root``. A ``.glb`` path is sent as
                :meth:`submit_glb` sends it.
            root: the folder the scene's ``file`` values are relative to. With a root, every file the
                scene references, with its dependencies (OBJ -> MTL -> textures, glTF -> buffers and
                images), is hashed; the blobs the server lacks are uploaded; the scene is sent with its
                ``assets`` manifest. Without one, ``file`` values resolve in the server's ``--assets``.
            priority: -1000..1000, higher runs first (default 0).
            progress: ``progress(sent_bytes, total_bytes)`` during uploads.
        """
        if isinstance(scene, os.PathLike) and str(scene).lower().endswith(".glb"):
            return self.submit_glb(scene, priority=priority, progress=progress)
        body = self._prepare(scene, root, progress)
        path = "/v1/jobs" + (f"?priority={int(priority)}" if priority is not None else "")
        return self._json("POST", path, body)["id"]

    def submit_glb(self, path: Union[str, "os.PathLike[str]"], *, width: Optional[int] = None,
                   height: Optional[int] = None, spp: Optional[int] = None, seconds: Optional[float] = None,
                   mode: Optional[str] = None, priority: Optional[int] = None,
                   progress: Optional[ProgressFn] = None) -> str:
        """Queues a GLB file alone (``POST /v1/jobs`` with ``Content-Type: model/gltf-binary``).

        The server renders it through its first camera (else one framing its bounds) with its lights
        (else an environment and a sun); ``GET /v1/jobs/ID/scene`` shows the scene it made. The optional
        arguments become the query ``width``, ``height``, ``spp``, ``seconds``, ``mode``, ``priority``.
        """
        query = {k: v for k, v in (("width", width), ("height", height), ("spp", spp), ("seconds", seconds),
                                   ("mode", mode), ("priority", priority)) if v is not None}
        url = "/v1/jobs" + ("?" + urllib.parse.urlencode(query) if query else "")
        size = os.path.getsize(path)
        with open(path, "rb") as f:
            body = _CountingReader(f, 0, size, progress)
            with self._request("POST", url, body, content_type="model/gltf-binary",
                               headers={"Content-Length": str(size)}) as r:
                return json.loads(r.read())["id"]

    def validate(self, scene: Scene, *, root: Optional[Union[str, "os.PathLike[str]"]] = None,
                 progress: Optional[ProgressFn] = None) -> Dict[str, Any]:
        """Cost probe without queueing (``POST /v1/validate``): triangles, BVH build time and memory, the
        time and error of one sample per pixel, the ETA. With ``root`` the files are uploaded first, as
        :meth:`submit` does."""
        return self._json("POST", "/v1/validate", self._prepare(scene, root, progress))

    def status(self, job: str) -> Dict[str, Any]:
        """The job's status document (``GET /v1/jobs/ID``)."""
        return self._json("GET", f"/v1/jobs/{job}")

    def scene(self, job: str) -> Dict[str, Any]:
        """The scene document the job renders (``GET /v1/jobs/ID/scene``)."""
        return self._json("GET", f"/v1/jobs/{job}/scene")

    def jobs(self, limit: Optional[int] = None, before: Optional[str] = None) -> List[Dict[str, Any]]:
        """Status documents, newest first (``GET /v1/jobs``); page with ``before`` = the last id seen."""
        query = {k: v for k, v in (("limit", limit), ("before", before)) if v is not None}
        return self._json("GET", "/v1/jobs" + ("?" + urllib.parse.urlencode(query) if query else ""))

    def list(self, limit: Optional[int] = None, before: Optional[str] = None) -> List[Dict[str, Any]]:
        """The same as :meth:`jobs`."""
        return self.jobs(limit, before)

    def cancel(self, job: str) -> Dict[str, Any]:
        """Cancels a job (``DELETE /v1/jobs/ID``): a queued job at once, a running one within a tile.
        Returns its status document."""
        return self._json("DELETE", f"/v1/jobs/{job}")

    def convergence(self, job: str) -> List[Dict[str, Any]]:
        """``[{"spp", "seconds", "error"}, ...]``, one entry per pass."""
        return self._json("GET", f"/v1/jobs/{job}/convergence")

    def image(self, job: str, fmt: str = "png", variant: Optional[str] = None) -> Tuple[bytes, int]:
        """(bytes, spp) of the latest image, partial while the job runs. ``fmt`` is ``png`` (8-bit sRGB)
        or ``exr`` (linear float); ``variant`` ``raw`` or ``denoised`` where the server offers them."""
        query = f"format={fmt}" + (f"&variant={variant}" if variant else "")
        with self._request("GET", f"/v1/jobs/{job}/image?{query}") as r:
            return r.read(), int(r.headers.get("X-Lucent-Spp", "0"))

    def save_image(self, job: str, path: Union[str, "os.PathLike[str]"], variant: Optional[str] = None) -> str:
        """Writes the latest image to ``path``; ``.exr`` gives linear float, anything else PNG."""
        fmt = "exr" if str(path).lower().endswith(".exr") else "png"
        data, _ = self.image(job, fmt, variant)
        with open(path, "wb") as f:
            f.write(data)
        return str(path)

    def events(self, job: str, reconnect: int = 3) -> Iterator[Event]:
        """Yields the job's server-sent events until its final one (``done``, ``failed``, ``cancelled``).

        Every event carries the job's whole state, so a stream that breaks is reopened (up to
        ``reconnect`` times in a row) and goes on from the server's current state.
        """
        failures = 0
        while True:
            try:
                with self._request("GET", f"/v1/jobs/{job}/events", stream=True) as r:
                    event: Optional[str] = None
                    data: List[str] = []
                    for raw in r:
                        failures = 0
                        line = raw.decode("utf-8").rstrip("\r\n")
                        if not line:
                            if event:
                                yield Event(event, json.loads("\n".join(data)) if data else {})
                                if event in FINAL_EVENTS:
                                    return
                            event, data = None, []
                        elif line.startswith(":"):
                            continue  # keepalive comment
                        elif line.startswith("event:"):
                            event = line[6:].strip()
                        elif line.startswith("data:"):
                            data.append(line[5:].strip())
            except (ServerUnreachable, OSError, http.client.HTTPException) as e:
                failures += 1
                if failures > reconnect:
                    if isinstance(e, ServerUnreachable):
                        raise
                    raise ServerUnreachable(self.server, f"event stream broke: {e}") from None
                time.sleep(0.5 * failures)
                continue
            # The stream ended without a final event (server shutting down): ask again.
            failures += 1
            if failures > reconnect:
                raise ServerUnreachable(self.server, "the event stream ended before the job did")
            time.sleep(0.5 * failures)

    def wait(self, job: str) -> Event:
        """Follows the job's events to the end; returns the final :class:`Event`."""
        last: Optional[Event] = None
        for last in self.events(job):
            pass
        assert last is not None
        return last

    def render(self, scene: Scene, output: Optional[Union[str, "os.PathLike[str]"]] = None, *,
               root: Optional[Union[str, "os.PathLike[str]"]] = None, priority: Optional[int] = None) -> Dict[str, Any]:
        """Submit, wait, and (when ``output`` is given and the job is done) save the image. Returns the
        final status document; raises :class:`LucentError` when the job failed or was cancelled."""
        job = self.submit(scene, root=root, priority=priority)
        final = self.wait(job)
        if final.name != "done":
            raise LucentError(200, final.name, final.data.get("error") or f"job {final.name}")
        if output is not None:
            self.save_image(job, output)
        return dict(final.data, id=job)
