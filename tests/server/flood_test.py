#!/usr/bin/env python3
"""Connection floods against a real lucentd (issue 16): idle and slowloris connections held open from one
loopback address while another address probes /healthz and POST /v1/jobs + GET /v1/jobs/ID.

Asserts, for each flood: p99 over 100 probes < BOUND ms, the server's RSS growth bounded, every flood
connection closed by the server within the header timeout (+ sweep and scheduling margin), and the
/metrics counters (refusals by the per-address cap, timeouts, open connections).

Usage: flood_test.py LUCENTD [--sanitized]   (prints the figures docs/api.md quotes)

Loopback only (127.0.0.0/8: the floods come from 127.0.0.2-4, the probes from 127.0.0.1); bounded: at
most 2 000 flood sockets at a time, 100 probes per flood, every wait has a deadline; ~1 minute.
"""
import json
import os
import re
import resource
import select
import socket
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lucentd_proc import TINY_SCENE, Lucentd  # noqa: E402

LUCENTD = sys.argv[1]
SANITIZED = "--sanitized" in sys.argv[2:]
BOUND_MS = 1000.0  # the goal; also under ASan (measured well inside it there too)
# RSS growth allowed while 2 000 connections are held: ~1 KiB of state each plus allocator slack. ASan's
# quarantine keeps freed memory (256 MiB by default), its redzones and shadow grow with every touched page,
# and detect_stack_use_after_return gives every frame with a 16 KiB read buffer a heap-allocated fake
# stack: measured 195 -> 993 MiB under ASan for the same floods that grow a Release lucentd by ~10 MiB. The
# Release run is the memory bound; under ASan the bound only catches runaway growth (LeakSanitizer checks
# at exit that nothing is lost).
RSS_BOUND_KIB = (2048 if SANITIZED else 48) * 1024
HEADER_TIMEOUT = 5  # seconds (--header-timeout); the default is 10, the test passes 5 to stay short

soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, min(hard, 8192)), hard))
if resource.getrlimit(resource.RLIMIT_NOFILE)[0] < 4500:
    print("flood_test: needs 4500 file descriptors, RLIMIT_NOFILE is", resource.getrlimit(resource.RLIMIT_NOFILE))
    sys.exit(1)


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


class Server(Lucentd):
    def __init__(self, data, *flags):
        super().__init__(LUCENTD, data, "--threads", "1", "--header-timeout", str(HEADER_TIMEOUT), *flags)

    def metrics(self):
        status, body, _ = self.request("GET", "/metrics")
        assert status == 200, status
        out = {}
        for line in body.decode().splitlines():
            m = re.match(r"^(lucent_http_[a-z_]+(?:\{[^}]*\})?) (\S+)$", line)
            if m:
                out[m.group(1)] = float(m.group(2))
        return out


class Flood:
    """`idle` connections that send nothing and `slow` ones that send a partial POST header and then one
    more header line every 0.5 s, all from `address`. A watcher thread records when the server closes
    each one (EOF or reset, after whatever answer it wrote)."""

    def __init__(self, port, address, idle, slow):
        self.socks, self.slow = [], []
        self.opened_at, self.closed_at = {}, {}
        self.opened = time.monotonic()
        for i in range(idle + slow):
            s = socket.socket()
            s.bind((address, 0))
            s.settimeout(5)
            s.connect(("127.0.0.1", port))
            s.setblocking(False)
            self.socks.append(s)
            self.opened_at[s.fileno()] = time.monotonic()
            if i >= idle:
                self.slow.append(s)
                try:
                    s.send(b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n")
                except OSError:
                    pass
        self.opened_all = time.monotonic()
        self.stopping = threading.Event()
        self.watcher = threading.Thread(target=self._watch, daemon=True)
        self.watcher.start()

    def _watch(self):
        poller = select.poll()
        by_fd = {s.fileno(): s for s in self.socks}
        for fd in by_fd:
            poller.register(fd, select.POLLIN)
        slow = {s.fileno() for s in self.slow}
        n, next_drip = 0, time.monotonic() + 0.5
        while not self.stopping.is_set() and len(self.closed_at) < len(by_fd):
            for fd, _ in poller.poll(100):
                try:
                    while by_fd[fd].recv(65536):
                        pass
                    closed = True  # recv returned b"": EOF
                except BlockingIOError:
                    closed = False
                except OSError:  # reset: closed with unread bytes
                    closed = True
                if closed:
                    self.closed_at[fd] = time.monotonic()
                    poller.unregister(fd)
                    slow.discard(fd)
            if time.monotonic() >= next_drip:
                n += 1
                next_drip += 0.5
                for fd in slow:
                    try:
                        by_fd[fd].send(b"X-Slow-%d: a\r\n" % n)
                    except OSError:
                        pass

    def held_longest(self):
        """(connections closed by the server, the longest any was held open before it closed it)."""
        held = [self.closed_at[fd] - self.opened_at[fd] for fd in self.closed_at]
        return len(held), max(held, default=0.0)

    def close(self):
        self.stopping.set()
        self.watcher.join(timeout=5)
        for s in self.socks:
            s.close()


def percentile(values, p):
    v = sorted(values)
    return v[max(0, min(len(v) - 1, int(round(p / 100 * len(v) + 0.5)) - 1))]


def probe(server, label):
    """100 /healthz and 100 POST /v1/jobs + GET /v1/jobs/ID from 127.0.0.1; returns the p99s (ms)."""
    health, jobs = [], []
    for _ in range(100):
        t = time.monotonic()
        status, body, _ = server.request("GET", "/healthz")
        health.append((time.monotonic() - t) * 1000)
        assert status == 200 and json.loads(body) == {"status": "ok"}, (status, body)
    for _ in range(100):
        t = time.monotonic()
        status, body, _ = server.request("POST", "/v1/jobs", TINY_SCENE)
        assert status == 202, (status, body)
        job = json.loads(body)["id"]
        status, body, _ = server.request("GET", "/v1/jobs/" + job)
        assert status == 200 and json.loads(body)["id"] == job, (status, body)
        jobs.append((time.monotonic() - t) * 1000)
    h50, h99, j50, j99 = percentile(health, 50), percentile(health, 99), percentile(jobs, 50), percentile(jobs, 99)
    print(f"  {label}: /healthz p50 {h50:.1f} ms p99 {h99:.1f} ms max {max(health):.1f} ms; "
          f"POST+GET p50 {j50:.1f} ms p99 {j99:.1f} ms max {max(jobs):.1f} ms")
    assert h99 < BOUND_MS, f"{label}: /healthz p99 {h99:.0f} ms"
    assert j99 < BOUND_MS, f"{label}: POST+GET p99 {j99:.0f} ms"
    return h99, j99


def wait_all_closed(flood, label):
    """Every flood connection must be closed by the server within the header timeout (+ the 0.1 s sweep
    and scheduling margin) of its own connect."""
    margin = 4 if SANITIZED else 2
    limit = flood.opened_all + HEADER_TIMEOUT + margin
    while len(flood.closed_at) < len(flood.socks) and time.monotonic() < limit:
        time.sleep(0.1)
    closed, longest = flood.held_longest()
    print(f"  {label}: {closed}/{len(flood.socks)} flood connections closed by the server, the longest held "
          f"{longest:.2f} s (--header-timeout {HEADER_TIMEOUT})")
    assert closed == len(flood.socks), f"{label}: {len(flood.socks) - closed} connections still open"
    assert longest <= HEADER_TIMEOUT + margin, f"{label}: a connection was held {longest:.1f} s"


with tempfile.TemporaryDirectory() as tmp:
    # 1. Defaults (per-address cap 128): each flood fills its address's cap, the rest is refused at accept.
    print("lucentd with default connection limits (--max-connections-per-address 128):")
    srv = Server(os.path.join(tmp, "a"))
    try:
        rss0 = rss_kib(srv.proc.pid)
        probe(srv, "no flood")
        idle = Flood(srv.port, "127.0.0.2", 1000, 0)
        m = srv.metrics()
        assert m['lucent_http_connections_refused_total{reason="per_address"}'] >= 1000 - 128, m
        probe(srv, "1000 idle from 127.0.0.2")
        slow = Flood(srv.port, "127.0.0.3", 0, 1000)
        probe(srv, "+ 1000 slowloris from 127.0.0.3")
        both = Flood(srv.port, "127.0.0.4", 1000, 1000)
        probe(srv, "+ 1000 idle and 1000 slowloris from 127.0.0.4")
        rss1 = rss_kib(srv.proc.pid)
        m = srv.metrics()
        print(f"  RSS {rss0 / 1024:.1f} MiB before, {rss1 / 1024:.1f} MiB under the floods")
        assert m['lucent_http_connections{state="waiting"}'] <= 3 * 128 + 5, m
        assert m['lucent_http_connections_refused_total{reason="per_address"}'] >= 4000 - 3 * 128, m
        assert rss1 - rss0 < RSS_BOUND_KIB, (rss0, rss1)
        for f, label in ((idle, "idle"), (slow, "slowloris"), (both, "idle+slowloris")):
            wait_all_closed(f, label)
            f.close()
        m = srv.metrics()
        assert m['lucent_http_timeouts_total{phase="idle"}'] >= 128, m
        assert m['lucent_http_timeouts_total{phase="header"}'] >= 128, m
        probe(srv, "after the floods")
    finally:
        srv.stop()

    # 2. Per-address cap lifted: all 2 000 flood connections are admitted and held by the epoll front,
    # none by an HTTP thread (64 of them), and the probes still answer at once.
    print("lucentd with --max-connections-per-address 5000:")
    srv = Server(os.path.join(tmp, "b"), "--max-connections-per-address", "5000")
    try:
        rss0 = rss_kib(srv.proc.pid)
        both = Flood(srv.port, "127.0.0.2", 1000, 1000)
        time.sleep(0.3)  # let the accept loop drain the listen backlog
        m = srv.metrics()
        assert m['lucent_http_connections{state="waiting"}'] >= 1990, m
        assert m['lucent_http_connections_refused_total{reason="per_address"}'] == 0, m
        probe(srv, "1000 idle + 1000 slowloris from 127.0.0.2, all admitted")
        rss1 = rss_kib(srv.proc.pid)
        print(f"  RSS {rss0 / 1024:.1f} MiB before, {rss1 / 1024:.1f} MiB with 2000 flood connections open")
        assert rss1 - rss0 < RSS_BOUND_KIB, (rss0, rss1)
        wait_all_closed(both, "idle+slowloris")
        both.close()
        m = srv.metrics()
        assert m['lucent_http_timeouts_total{phase="idle"}'] >= 1000, m
        assert m['lucent_http_timeouts_total{phase="header"}'] >= 1000, m
        assert m['lucent_http_connections{state="waiting"}'] == 0, m
        rss2 = rss_kib(srv.proc.pid)
        print(f"  RSS {rss2 / 1024:.1f} MiB after the flood closed")
    finally:
        srv.stop()
print("flood_test: ok")
