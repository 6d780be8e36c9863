#!/usr/bin/env python3
"""disk_full_everywhere, end to end (issue 27; the policy in docs/api.md, "Storage failures").

lucentd with --data on a 3 MiB tmpfs, three 512x512 Cornell jobs whose PNG and EXR together need more than
the disk has: no job is `done` without both images, one that cannot store them is given back `queued`
with error_code disk_full, /healthz answers 503 storage_failing and /metrics lucent_storage_ok 0, the log says it once.
The disk filled to the last byte: a submission is refused 507 disk_full (nothing accepted). The disk
grown: every held job finishes with a readable PNG and EXR, /healthz is 200 again, a new job is done.

Usage: disk_full_test.py LUCENTD SCENES_DIR [SIZE [SPP]] (default 512 1; issue 27's must-show row is 1024 4;
it prints each job's state when the disk is full and after it grew). Needs root to mount the tmpfs (CI runs as root): exits 77,
which ctest reports as skipped, with the reason, where it cannot mount.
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
from lucentd_proc import free_port, http_request  # noqa: E402

LUCENTD, SCENES = sys.argv[1], sys.argv[2]
SIZE = int(sys.argv[3]) if len(sys.argv) > 3 else 512
SPP = int(sys.argv[4]) if len(sys.argv) > 4 else 1
PORT = free_port()


def req(method, path, body=None):
    return http_request(PORT, method, path, body, timeout=30)


def status(job):
    return json.loads(req("GET", f"/v1/jobs/{job}")[1])


def wait(pred, timeout, what, jobs=()):
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}: " + "; ".join(json.dumps(status(j)) for j in jobs))


def check_images(job):
    png = req("GET", f"/v1/jobs/{job}/image?format=png")
    exr = req("GET", f"/v1/jobs/{job}/image?format=exr")
    assert png[0] == 200 and png[1][:8] == b"\x89PNG\r\n\x1a\n", (job, png[0])
    assert exr[0] == 200 and exr[1][:4] == b"\x76\x2f\x31\x01", (job, exr[0])
    return len(png[1]), len(exr[1])


root = tempfile.mkdtemp(prefix="lucent-diskfull-")
data = os.path.join(root, "data")
os.mkdir(data)
if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", data], capture_output=True).returncode != 0:
    print("disk_full_test: skipped: cannot mount a tmpfs (needs root, as on CI)")
    shutil.rmtree(root, ignore_errors=True)
    sys.exit(77)

log_path = os.path.join(root, "lucentd.log")
proc = None
try:
    scene = json.load(open(os.path.join(SCENES, "cornell.json")))
    scene["film"] = {"width": SIZE, "height": SIZE}
    scene["render"].update({"spp": SPP, "max_depth": 4})
    body = json.dumps(scene).encode()
    with open(log_path, "w") as log:
        proc = subprocess.Popen([LUCENTD, "--port", str(PORT), "--data", data, "--assets", SCENES], stderr=log)
    end = time.time() + 20
    while True:
        try:
            req("GET", "/healthz")
            break
        except OSError:
            if time.time() > end:
                raise
            time.sleep(0.05)

    jobs = []
    for _ in range(3):
        code, b = req("POST", "/v1/jobs", body)
        assert code == 202, (code, b)
        jobs.append(json.loads(b)["id"])

    # A job whose images the disk refused is back in the queue with the code (the first one's fit);
    # none is done without both images, none is failed.
    wait(lambda: any(status(j).get("retries", 0) >= 1 for j in jobs), 30, "a job to be given back", jobs)
    for j in jobs:
        st = status(j)
        assert st["state"] in ("queued", "running", "done"), st
        if st["state"] == "done":
            check_images(j)
        if st["state"] == "queued" and st.get("retries"):
            assert st["error_code"] == "disk_full", st
            assert "could not be stored" in st["error"], st
    t0 = time.time()
    for j in jobs:
        st = status(j)
        print(f"full:  {j} {st['state']:8} error_code={st.get('error_code')} retries={st.get('retries', 0)}")
    code, health = req("GET", "/healthz")
    assert code == 503, (code, health)
    health = json.loads(health)
    assert health["status"] == "storage_failing", health
    assert any(a["area"] == "images" and a["code"] == "disk_full" for a in health["storage"]), health
    metrics = req("GET", "/metrics")[1].decode()
    assert "lucent_storage_ok 0" in metrics, metrics
    assert 'lucent_storage_failing{area="images"} 1' in metrics

    # The disk to its last byte: the job database refuses a submission; nothing is accepted.
    with open(os.path.join(data, "ballast"), "wb") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        except OSError:
            pass
    big = dict(scene, description="x" * 300000)  # new database pages, whatever the WAL holds
    code, b = req("POST", "/v1/jobs", json.dumps(big).encode())
    assert code == 507, (code, b)
    assert json.loads(b)["error"]["code"] == "disk_full", b
    assert len(json.loads(req("GET", "/v1/jobs")[1])) == 3

    # Space is back: the held jobs resume and finish with both images; a new job too.
    os.remove(os.path.join(data, "ballast"))
    # Room for every image and a checkpoint (48 bytes a pixel) besides: 64 MiB at 512^2.
    grown = max(64, 4 * 48 * SIZE * SIZE >> 20)
    subprocess.run(["mount", "-o", f"remount,size={grown}m", data], check=True)
    code, b = req("POST", "/v1/jobs", body)
    assert code == 202, (code, b)
    jobs.append(json.loads(b)["id"])
    wait(lambda: all(status(j)["state"] == "done" for j in jobs), 60, "every job to finish", jobs)
    for j in jobs:
        png, exr = check_images(j)
        print(f"grown: {j} done, PNG {png} B and EXR {exr} B readable ({time.time() - t0:.1f} s after the disk was full)")
    wait(lambda: req("GET", "/healthz")[0] == 200, 10, "/healthz to be 200")
    assert "lucent_storage_ok 1" in req("GET", "/metrics")[1].decode()

    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 0
    proc = None
    lines = [json.loads(l) for l in open(log_path) if l.startswith("{")]
    failing = [l for l in lines if l.get("event") == "storage_failing" and l.get("area") == "images"]
    assert len(failing) == 1, failing  # once per change of state, not once per failed write
    assert not [l for l in lines if l.get("event") == "claim_failed"]
    assert [l for l in lines if l.get("event") == "storage_recovered" and l.get("area") == "images"]
    print("disk_full_test: ok")
finally:
    if proc:
        proc.kill()
        proc.wait()
        sys.stderr.write("".join(l for l in open(log_path) if '"request"' not in l)[-6000:])
    subprocess.run(["umount", "-l", data])
    shutil.rmtree(root, ignore_errors=True)
