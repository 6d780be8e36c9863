#!/usr/bin/env python3
"""poison_job_dead_letter for the embedded queue, through real processes (issue 27).

A job that kills its lucentd every time it runs (the test-only crash hook: LUCENT_TEST_CRASH_MARKER,
a marker in the scene, SIGKILL as the OOM killer sends it), lucentd restarted after every death as
compose's `restart: unless-stopped` does: the job ends `failed` after its 3 attempts with
error_code attempts_exhausted and a message saying so, and the job queued behind it is done with its
images. Three crashes, four starts, a few seconds.

Usage: poison_test.py LUCENTD
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lucentd_proc import TINY_SCENE, free_port, http_request  # noqa: E402

LUCENTD = sys.argv[1]
MARKER = "poison-pill-issue-27"
PORT = free_port()
root = tempfile.mkdtemp(prefix="lucent-poison-")
data = os.path.join(root, "data")
log_path = os.path.join(root, "lucentd.log")


def req(method, path, body=None):
    return http_request(PORT, method, path, body, timeout=10)


def start(workers):
    env = dict(os.environ, LUCENT_TEST_CRASH_MARKER=MARKER)
    log = open(log_path, "a")
    p = subprocess.Popen([LUCENTD, "--port", str(PORT), "--data", data, "--assets", root, "--workers", str(workers)],
                         stderr=log, env=env)
    end = time.time() + 20
    while time.time() < end:
        if p.poll() is not None:
            return p  # died already (crashed on its first claim): the caller sees it
        try:
            req("GET", "/healthz")
            return p
        except OSError:
            time.sleep(0.02)
    p.kill()
    raise AssertionError("lucentd did not start")


proc = None
try:
    poison = json.loads(TINY_SCENE)
    poison["description"] = MARKER  # the marker the crash hook looks for
    # Both accepted first, by a lucentd with no worker, so that the order is known.
    proc = start(0)
    code, b = req("POST", "/v1/jobs", json.dumps(poison).encode())
    assert code == 202, (code, b)
    bad = json.loads(b)["id"]
    code, b = req("POST", "/v1/jobs", TINY_SCENE.encode())
    assert code == 202, (code, b)
    good = json.loads(b)["id"]
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 0

    # compose's restart loop: run until it dies, start it again.
    crashes, starts = 0, 0
    while True:
        proc = start(1)
        starts += 1
        deadline = time.time() + 30
        while proc.poll() is None and time.time() < deadline:
            try:
                if json.loads(req("GET", f"/v1/jobs/{good}")[1])["state"] == "done":
                    break
            except OSError:
                pass
            time.sleep(0.05)
        if proc.poll() is None:
            break  # alive and the good job done
        assert proc.returncode == -signal.SIGKILL, proc.returncode
        crashes += 1
        assert crashes <= 5, "the poison job was retried without bound"

    st = json.loads(req("GET", f"/v1/jobs/{bad}")[1])
    assert st["state"] == "failed", st
    assert st["error_code"] == "attempts_exhausted", st
    assert "each of its 3 attempts" in st["error"] and "not retried" in st["error"], st
    assert st["attempts"] == 3, st
    assert crashes == 3 and starts == 4, (crashes, starts)
    ok = json.loads(req("GET", f"/v1/jobs/{good}")[1])
    assert ok["state"] == "done", ok
    assert req("GET", f"/v1/jobs/{good}/image?format=png")[0] == 200
    assert req("GET", f"/v1/jobs/{good}/image?format=exr")[0] == 200
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 0
    proc = None
    print(f"poison_test: ok ({crashes} crashes, {starts} starts; the job behind it done)")
finally:
    if proc and proc.poll() is None:
        proc.kill()
        proc.wait()
    if sys.exc_info()[0] is not None:
        sys.stderr.write("".join(l for l in open(log_path) if '"request"' not in l)[-5000:])
    shutil.rmtree(root, ignore_errors=True)
