"""A lucentd process on a free loopback port, and one request to it, for the Python server tests."""
import http.client
import json
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request

# An 8x8, 1-spp scene: submissions that cost the renderer nothing.
TINY_SCENE = json.dumps({
    "film": {"width": 8, "height": 8},
    "camera": {"type": "perspective", "position": [0, 1, 4], "look_at": [0, 1, 0], "up": [0, 1, 0], "fov_y": 40},
    "render": {"mode": "path", "spp": 1, "max_depth": 1, "seed": 0},
    "materials": {"white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]}},
    "shapes": [{"type": "sphere", "center": [0, 1, 0], "radius": 1, "material": "white"}],
    "lights": [{"type": "point", "position": [0, 5, 2], "intensity": [50, 50, 50]}],
})


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def has_blob_store(url):
    """False when POST /v1/blobs/missing is 404 "no such route" (a lucentd without the asset store of
    issue 26; the client tests then fail). Any other answer, good or bad, is the tests' to judge."""
    req = urllib.request.Request(url + "/v1/blobs/missing", data=b'{"blobs": []}', method="POST",
                                 headers={"Content-Type": "application/json"})
    try:
        urllib.request.urlopen(req, timeout=10).read()
        return True
    except urllib.error.HTTPError as e:
        return e.code != 404


class Lucentd:
    def __init__(self, lucentd, data, *flags, assets=None):
        """`assets`: the --assets folder (default: `data`)."""
        self.port = free_port()
        self.proc = subprocess.Popen([lucentd, "--port", str(self.port), "--data", data, "--assets", assets or data,
                                      "--log-level", "warn", *flags], stderr=subprocess.DEVNULL)
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                if self.request("GET", "/healthz")[0] == 200:
                    return
            except OSError:
                time.sleep(0.05)
        self.proc.kill()
        raise RuntimeError("lucentd did not start")

    def request(self, method, path, body=None, source="127.0.0.1", token=None):
        """One request on a new connection from `source`: (status, body bytes, Retry-After or None)."""
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=10, source_address=(source, 0))
        headers = {"Content-Type": "application/json"} if body else {}
        if token:
            headers["Authorization"] = "Bearer " + token
        try:
            c.request(method, path, body=body, headers=headers)
            r = c.getresponse()
            return r.status, r.read(), r.getheader("Retry-After")
        finally:
            c.close()

    def stop(self):
        """SIGTERM; the server must exit 0 within 20 s."""
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise
        assert self.proc.returncode == 0, f"lucentd exited with {self.proc.returncode}"


def http_request(port, method, path, body=None, timeout=30):
    """(status, body) of one request to lucentd on `port`; HTTP errors are answers, not exceptions."""
    r = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=body, method=method)
    try:
        with urllib.request.urlopen(r, timeout=timeout) as resp:
            return resp.status, resp.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
