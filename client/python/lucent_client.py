"""Stdlib-only client for lucentd's REST API (docs/api.md).

    from lucent_client import Client
    c = Client("http://127.0.0.1:8080")
    job = c.submit(scene_dict)                 # -> job id
    for event, data in c.events(job):          # server-sent events until done/failed/cancelled
        print(event, data.get("progress"))
    c.save_image(job, "out.png")               # or .exr
"""
import json
import urllib.error
import urllib.request

__all__ = ["Client", "LucentError"]

FINAL_EVENTS = ("done", "failed", "cancelled")


class LucentError(Exception):
    """An error answer: HTTP status plus the server's envelope {"error": {"code", "message", "pointer"?}}."""

    def __init__(self, status, code, message, pointer=None, retry_after=None):
        where = f" at {pointer}" if pointer else ""
        super().__init__(f"HTTP {status} {code}: {message}{where}")
        self.status, self.code, self.message, self.pointer = status, code, message, pointer
        self.retry_after = retry_after


class Client:
    def __init__(self, server="http://127.0.0.1:8080", token=None, timeout=30.0):
        self.server = server.rstrip("/")
        self.token = token
        self.timeout = timeout

    # -- plumbing ---------------------------------------------------------------------------------
    def _request(self, method, path, body=None, stream=False):
        headers = {"Accept": "application/json"}
        if body is not None:
            headers["Content-Type"] = "application/json"
        if self.token:
            headers["Authorization"] = "Bearer " + self.token
        req = urllib.request.Request(self.server + path, data=body, method=method, headers=headers)
        try:
            return urllib.request.urlopen(req, timeout=None if stream else self.timeout)
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                err = json.loads(raw)["error"]
            except (ValueError, KeyError, TypeError):
                err = {"code": "http_error", "message": raw.decode("utf-8", "replace")[:200]}
            raise LucentError(e.code, err.get("code"), err.get("message"), err.get("pointer"),
                              e.headers.get("Retry-After")) from None

    def _json(self, method, path, body=None):
        with self._request(method, path, body) as r:
            return json.loads(r.read())

    # -- API ----------------------------------------------------------------------------------------
    def submit(self, scene, priority=None):
        """Queues a scene (dict or JSON text); returns the job id once the server has stored it."""
        body = scene if isinstance(scene, (bytes, str)) else json.dumps(scene)
        if isinstance(body, str):
            body = body.encode()
        path = "/v1/jobs" + (f"?priority={int(priority)}" if priority is not None else "")
        return self._json("POST", path, body)["id"]

    def validate(self, scene):
        """Cost probe without queueing: triangles, BVH build time and memory, 1-spp time/error, ETA."""
        body = scene if isinstance(scene, (bytes, str)) else json.dumps(scene)
        return self._json("POST", "/v1/validate", body.encode() if isinstance(body, str) else body)

    def status(self, job):
        return self._json("GET", f"/v1/jobs/{job}")

    def jobs(self):
        return self._json("GET", "/v1/jobs")

    def cancel(self, job):
        return self._json("DELETE", f"/v1/jobs/{job}")

    def convergence(self, job):
        return self._json("GET", f"/v1/jobs/{job}/convergence")

    def image(self, job, fmt="png"):
        """(bytes, spp) of the latest image: partial while the job runs."""
        with self._request("GET", f"/v1/jobs/{job}/image?format={fmt}") as r:
            return r.read(), int(r.headers.get("X-Lucent-Spp", "0"))

    def save_image(self, job, path):
        fmt = "exr" if str(path).lower().endswith(".exr") else "png"
        data, _ = self.image(job, fmt)
        with open(path, "wb") as f:
            f.write(data)
        return path

    def events(self, job):
        """Yields (event, data) from the job's event stream until its final event."""
        with self._request("GET", f"/v1/jobs/{job}/events", stream=True) as r:
            event, data = None, []
            for raw in r:
                line = raw.decode("utf-8").rstrip("\r\n")
                if not line:
                    if event:
                        payload = json.loads("\n".join(data)) if data else {}
                        yield event, payload
                        if event in FINAL_EVENTS:
                            return
                    event, data = None, []
                elif line.startswith(":"):
                    continue  # keepalive comment
                elif line.startswith("event:"):
                    event = line[6:].strip()
                elif line.startswith("data:"):
                    data.append(line[5:].strip())

    def wait(self, job):
        """Follows the stream to the end; returns the final (event, data)."""
        last = None
        for last in self.events(job):
            pass
        return last
