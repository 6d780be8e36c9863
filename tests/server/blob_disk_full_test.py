#!/usr/bin/env python3
"""A full disk under the blob store answers 507 insufficient_storage, never another 5xx, and leaves
nothing of the upload (issue 26).

  blob_disk_full_test.py LUCENTD

lucentd runs in a private mount namespace (unshare) whose --data is a 3 MiB tmpfs: a 4 MiB upload
fills it mid-body. Exit 77 (skipped) where the kernel gives no such namespace.
"""
import hashlib
import http.client
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lucentd_proc import free_port  # noqa: E402

LUCENTD = sys.argv[1]
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


def request(port, method, path, body=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        c.request(method, path, body=body, headers={"Content-Type": "application/octet-stream"} if body else {})
        r = c.getresponse()
        return r.status, r.read()
    finally:
        c.close()


def metric(port, name):
    for line in request(port, "GET", "/metrics")[1].decode().splitlines():
        if line.startswith(name + " "):
            return float(line.split()[1])
    return None


def namespace_prefix():
    for prefix in (["unshare", "-m"], ["unshare", "-r", "-m"]):
        if subprocess.run(prefix + ["sh", "-c", "mount -t tmpfs -o size=1m tmpfs /mnt 2>/dev/null || "
                                                "mount -t tmpfs -o size=1m tmpfs /tmp"],
                          capture_output=True).returncode == 0:
            return prefix
    return None


prefix = namespace_prefix()
if prefix is None:
    print("skipped: no private mount namespace with a tmpfs here")
    sys.exit(77)

with tempfile.TemporaryDirectory(prefix="lucent-diskfull-") as work:
    data = os.path.join(work, "data")
    os.makedirs(data)
    port = free_port()
    script = 'mount -t tmpfs -o size=3m tmpfs "$1" && exec "$2" --port "$3" --data "$1" --assets "$1" --log-level warn'
    proc = subprocess.Popen(prefix + ["sh", "-c", script, "sh", data, LUCENTD, str(port)],
                            stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                if request(port, "GET", "/healthz")[0] == 200:
                    break
            except OSError:
                time.sleep(0.05)
        else:
            raise RuntimeError("lucentd did not start")
        # The namespace's view of the data folder, from outside it.
        root = f"/proc/{proc.pid}/root" + os.path.abspath(data)

        big = os.urandom(4 << 20)
        status, body = request(port, "PUT", "/v1/blobs/" + hashlib.sha256(big).hexdigest(), big)
        check(status == 507, f"4 MiB onto a 3 MiB disk: 507 (got {status} {body[:200]!r})")
        if status == 507:
            check(json.loads(body)["error"]["code"] == "insufficient_storage", "the envelope says insufficient_storage")
        check(os.listdir(root + "/blobs/tmp") == [], "no temporary file is left")
        check(os.listdir(root + "/blobs/sha256") == [], "no blob is visible")
        check(metric(port, "lucent_blob_write_failures_total") == 1, "the failure is counted")
        check(metric(port, "lucent_blob_store_bytes") == 0, "the store holds nothing")

        small = os.urandom(100 << 10)
        status, _ = request(port, "PUT", "/v1/blobs/" + hashlib.sha256(small).hexdigest(), small)
        check(status == 201, f"a blob that fits is stored afterwards (got {status})")
        status, got = request(port, "GET", "/v1/blobs/" + hashlib.sha256(small).hexdigest())
        check(status == 200 and got == small, "and read back")
        check(request(port, "GET", "/healthz")[0] == 200, "the server still answers")
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        err = proc.stderr.read().decode(errors="replace")
        if failures:
            print(err[-3000:])

sys.exit(1 if failures else 0)
