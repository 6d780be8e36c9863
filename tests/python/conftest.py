"""pytest fixtures for the Python client's tests: a real lucentd on a free loopback port, with an empty
--assets folder, so scene files can only arrive by upload.

Options (or environment): --lucentd PATH (LUCENTD), --lucent PATH (LUCENT_CLI; the CLI renders the
local references). Run: python3 -m pytest tests/python --lucentd build/bin/lucentd --lucent build/bin/lucent
"""
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
sys.path.insert(0, str(REPO / "tests" / "server"))
from lucentd_proc import free_port, has_blob_store  # noqa: E402


def pytest_addoption(parser):
    parser.addoption("--lucentd", default=os.environ.get("LUCENTD", str(REPO / "build" / "bin" / "lucentd")))
    parser.addoption("--lucent", default=os.environ.get("LUCENT_CLI", str(REPO / "build" / "bin" / "lucent")))


class Server:
    """One lucentd process; `url`, `data`, `assets` (empty), and `metric(name)` from /metrics."""

    def __init__(self, lucentd, root, *flags):
        self.data = root / "data"
        self.assets = root / "assets"
        self.data.mkdir()
        self.assets.mkdir()
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = open(root / "lucentd.log", "wb")
        self.proc = subprocess.Popen([lucentd, "--port", str(self.port), "--data", str(self.data), "--assets",
                                      str(self.assets), "--publish-ms", "50", *flags], stderr=self.log)
        deadline = time.time() + 30
        while True:
            try:
                urllib.request.urlopen(self.url + "/healthz", timeout=1).read()
                break
            except OSError:
                if time.time() > deadline or self.proc.poll() is not None:
                    self.stop()
                    raise RuntimeError(f"lucentd did not start (log: {root / 'lucentd.log'})")
                time.sleep(0.05)

    def metric(self, name):
        text = urllib.request.urlopen(self.url + "/metrics", timeout=10).read().decode()
        total = 0.0
        found = False
        for line in text.splitlines():
            if line.startswith(name) and (line[len(name)] in " {"):
                total += float(line.rsplit(" ", 1)[1])
                found = True
        if not found:
            raise KeyError(f"/metrics has no {name}")
        return total

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def _executable(request, option, env):
    path = request.config.getoption(option)
    if not os.access(path, os.X_OK):
        pytest.fail(f"{option[2:]} not found at {path} ({option} or {env})")
    return path


@pytest.fixture(scope="session")
def lucentd_path(request):
    return _executable(request, "--lucentd", "LUCENTD")


@pytest.fixture(scope="session")
def lucent_path(request):
    return _executable(request, "--lucent", "LUCENT_CLI")


@pytest.fixture(scope="session")
def server(lucentd_path, tmp_path_factory):
    s = Server(lucentd_path, tmp_path_factory.mktemp("lucentd"))
    yield s
    s.stop()


@pytest.fixture(scope="session")
def blobs(server):
    # The blob routes are part of lucentd since issue 26: an absent route is a failure, not a skip.
    assert has_blob_store(server.url), "POST /v1/blobs/missing is 404: this lucentd has no blob store"


@pytest.fixture
def client(server):
    from lucent_client import Client
    return Client(server.url, timeout=30)


@pytest.fixture
def blender_quad_glb():
    return DATA / "blender" / "textured_quad.glb"


@pytest.fixture(autouse=True)
def _no_proxy(monkeypatch):
    # urllib honours http_proxy; the tests talk to loopback only.
    for var in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY"):
        monkeypatch.delenv(var, raising=False)
