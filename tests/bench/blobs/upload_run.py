#!/usr/bin/env python3
"""Upload throughput of PUT /v1/blobs/{sha256} on loopback and lucentd's memory while it streams (issue
26: >= 200 MB/s for a 200 MB blob, RSS growth <= 16 MB: the body goes to disk, never whole in memory).

  tests/bench/blobs/upload_run.py [BUILD_DIR] [MB] [ROUNDS] [DATA_PARENT]   (defaults: build 200 5 /tmp)

Each round uploads a new blob of MB megabytes (8 distinct bytes, then one random file) with
socket.sendfile, timed from the first byte sent to the 201; the bytes are hashed, written, fsync'ed and
renamed by the server within that time. A round of the same bytes again (200: read and dropped, no
disk) shows the transport alone. `dd conv=fsync` of the same file onto the same file system is the
disk's own figure beside it: an fsync'ed upload cannot beat it. lucentd's CPU seconds per stored upload
say what one free core gives: on a loaded machine the upload waits for a core, not for the disk.
Medians; the machine may be shared.
"""
import hashlib
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time

here = os.path.dirname(os.path.abspath(__file__))
build = sys.argv[1] if len(sys.argv) > 1 else "build"
mb = int(sys.argv[2]) if len(sys.argv) > 2 else 200
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 5
parent = sys.argv[4] if len(sys.argv) > 4 else tempfile.gettempdir()
lucentd = os.path.join(build, "bin", "lucentd")


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def status_kb(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return -1


def cpu_seconds(pid):
    """User and system CPU seconds of the process so far."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    return int(fields[11]) / tick, int(fields[12]) / tick


def upload(port, digest, prefix, path, size):
    """Seconds from the first byte to the whole answer, and the status."""
    s = socket.create_connection(("127.0.0.1", port))
    head = (f"PUT /v1/blobs/{digest} HTTP/1.1\r\nHost: bench\r\nContent-Length: {size + len(prefix)}\r\n"
            "Content-Type: application/octet-stream\r\n\r\n").encode()
    t0 = time.perf_counter()
    s.sendall(head + prefix)
    with open(path, "rb") as f:
        s.sendfile(f)
    answer = b""
    while b"\r\n\r\n" not in answer:
        chunk = s.recv(65536)
        if not chunk:
            break
        answer += chunk
    t = time.perf_counter() - t0
    s.close()
    return t, int(answer.split(b" ")[1]) if answer.startswith(b"HTTP/1.1 ") else 0


work = tempfile.mkdtemp(prefix="lucent-upload-bench-", dir=parent)
proc = None
try:
    blob = os.path.join(work, "blob.bin")
    with open(blob, "wb") as f:
        for _ in range(mb):
            f.write(os.urandom(1_000_000))
    size = os.path.getsize(blob)
    data = os.path.join(work, "data")
    port = free_port()
    proc = subprocess.Popen([lucentd, "--port", str(port), "--data", data, "--log-level", "warn",
                             "--max-blob-bytes", str(size + 64)], stderr=subprocess.DEVNULL)
    for _ in range(300):
        try:
            socket.create_connection(("127.0.0.1", port)).close()
            break
        except OSError:
            time.sleep(0.1)
    time.sleep(0.5)
    rss0 = status_kb(proc.pid, "VmRSS")
    times = []
    cpu0 = cpu_seconds(proc.pid)
    for r in range(rounds):
        prefix = r.to_bytes(8, "little")
        h = hashlib.sha256(prefix)
        with open(blob, "rb") as f:
            while chunk := f.read(1 << 20):
                h.update(chunk)
        t, status = upload(port, h.hexdigest(), prefix, blob, size)
        if status != 201:
            sys.exit(f"round {r}: HTTP {status}")
        times.append(t)
        print(f"round {r}: {size / t / 1e6:7.1f} MB/s ({t:.3f} s)", flush=True)
    cpu1 = cpu_seconds(proc.pid)
    again = []
    for _ in range(3):
        t, status = upload(port, h.hexdigest(), prefix, blob, size)
        if status != 200:
            sys.exit(f"again: HTTP {status}")
        again.append(t)
    hwm = status_kb(proc.pid, "VmHWM")
    rss1 = status_kb(proc.pid, "VmRSS")
    dd = []
    for _ in range(3):
        target = os.path.join(data, "dd.bin")
        t0 = time.perf_counter()
        subprocess.run(["dd", f"if={blob}", f"of={target}", "bs=1M", "conv=fsync"], check=True, capture_output=True)
        dd.append(time.perf_counter() - t0)
        os.unlink(target)
    print(f"lucentd {lucentd}; {rounds} uploads of {size / 1e6:.0f} MB to {data}")
    print(f"upload, stored (hash + write + fsync + rename): median {size / statistics.median(times) / 1e6:.1f} MB/s "
          f"(min {size / max(times) / 1e6:.1f}, max {size / min(times) / 1e6:.1f})")
    print(f"upload, already stored (read and dropped):      median {size / statistics.median(again) / 1e6:.1f} MB/s")
    print(f"dd conv=fsync of the same file there:           median {size / statistics.median(dd) / 1e6:.1f} MB/s")
    user, system = (cpu1[i] - cpu0[i] for i in range(2))
    print(f"lucentd CPU per stored upload: {user / rounds:.2f} s user + {system / rounds:.2f} s system "
          f"(one free core would take {size * rounds / (user + system) / 1e6:.0f} MB/s)")
    print(f"lucentd RSS before {rss0} kB, after {rss1} kB, peak {hwm} kB: growth {hwm - rss0} kB")
finally:
    if proc:
        proc.terminate()
        proc.wait()
    shutil.rmtree(work, ignore_errors=True)
