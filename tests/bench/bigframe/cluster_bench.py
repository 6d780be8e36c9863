#!/usr/bin/env python3
"""Big frames on the Redis cluster (issue 15): one Cornell box job on redis + 1 API + N workers of one
thread each (the command lines of deploy/cluster.sh --dry-run, spool on), for each N given.

  tests/bench/bigframe/cluster_bench.py BIN_DIR [--size 1920x1080] [--spp 64] [--workers 1,2] [--control]

Prints per run: the job's time (its record's created_at to finished_at), peak RSS (VmHWM) of Redis, the API and each worker,
Redis's own used_memory_peak, the append-only file's growth during the job next to the size of the
final image as a zip-compressed float EXR (one compressed frame), and whether the images of the runs are
bitwise equal (EXR pixels and header, the encoding date aside). --control also times two single-thread
`lucent render` processes at once against one (0.5: the machine had two free cores). Memory and AOF
figures do not depend on the machine's load; times do (run those on a quiet machine). CPU seconds
(user + sys from /proc) of every process during the job, each worker's by phase (the worker_cpu line it
logs at exit) and the idle tail (how long before the end each worker stopped rendering) show the farm's
own work apart from rendering on a loaded machine too.
"""
import argparse
import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tests", "redis"))
from exrbytes import blank_date  # noqa: E402


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http(port, method, path, body=None, timeout=30):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method)
    with urllib.request.urlopen(req, timeout=timeout) as r:
        return r.read()


def hwm_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid):
    """user + sys CPU seconds of a live process (all its threads, also those that ended)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def worker_phases(log_path):
    """The worker_cpu line a worker logs when it stops (seconds by phase)."""
    try:
        with open(log_path, errors="replace") as f:
            for line in f:
                if '"worker_cpu"' in line:
                    try:
                        return json.loads(line)
                    except ValueError:
                        pass
    except OSError:
        pass
    return None


def dir_bytes(d):
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs)


def scene(w, h, spp):
    with open(os.path.join(ROOT, "scenes", "cornell.json")) as f:
        s = json.load(f)
    s["film"] = {"width": w, "height": h}
    s["render"]["spp"] = spp
    return s


def run(bin_dir, workers, s):
    d = tempfile.mkdtemp(prefix="lucent-bench-")
    rport, port = free_port(), free_port()
    out = subprocess.run([os.path.join(ROOT, "deploy", "cluster.sh"), "--dry-run", "--bin", bin_dir, "--data", d,
                          "--port", str(port), "--redis-port", str(rport), "--threads", "1"],
                         check=True, capture_output=True, text=True).stdout
    cmds = {role: shlex.split(rest) for role, _, rest in (l.partition(":") for l in out.splitlines())}
    for sub in ("redis", "api", "worker", "logs", "spool"):
        os.makedirs(os.path.join(d, sub), exist_ok=True)
    procs = []
    try:
        log = lambda n: open(os.path.join(d, "logs", n + ".log"), "ab")
        redis = subprocess.Popen(cmds["redis"], stdout=log("redis"), stderr=subprocess.STDOUT)
        procs.append(redis)
        cli = lambda *a: subprocess.run(["redis-cli", "-p", str(rport), *a], capture_output=True, text=True).stdout
        for _ in range(100):
            if cli("ping").strip() == "PONG":
                break
            time.sleep(0.1)
        api = subprocess.Popen(cmds["api"], stdout=log("api"), stderr=subprocess.STDOUT)
        procs.append(api)
        ws = [subprocess.Popen(cmds["worker"], stdout=log(f"w{i}"), stderr=subprocess.STDOUT) for i in range(workers)]
        procs += ws
        for _ in range(300):
            try:
                http(port, "GET", "/healthz")
                break
            except OSError:
                time.sleep(0.1)
        time.sleep(1.0)  # workers connected and blocking on the streams
        aof0 = dir_bytes(os.path.join(d, "redis"))
        named = [("redis", redis), ("api", api)] + [(f"w{i}", w) for i, w in enumerate(ws)]
        cpu0 = {n: cpu_s(p.pid) for n, p in named}
        self0 = sum(os.times()[:2])
        t0 = time.time()
        job = json.loads(http(port, "POST", "/v1/jobs", s))["id"]
        # The workers' CPU sampled while the job runs: when each last rendered (the idle tail). Polled
        # slowly: the poll itself costs the API, Redis and this process CPU that the workers compete for.
        samples = []
        while True:
            st = json.loads(http(port, "GET", f"/v1/jobs/{job}"))
            samples.append((time.time(), [cpu_s(w.pid) for w in ws]))
            if st["state"] in ("done", "failed", "cancelled"):
                break
            time.sleep(0.5)
        t1 = time.time()
        cpu1 = {n: cpu_s(p.pid) for n, p in named}
        self1 = sum(os.times()[:2])
        # The job's own time from its record (Redis's clock), not this poll's resolution.
        elapsed = st.get("finished_at", 0) - st.get("created_at", 0)
        if not elapsed > 0:
            elapsed = t1 - t0
        busy_until = []
        for i in range(len(ws)):
            last = samples[0][0]
            for (ta, ca), (tb, cb) in zip(samples, samples[1:]):
                if cb[i] - ca[i] > 0.1 * (tb - ta):  # (not 0.5: on a loaded machine a busy worker gets less)
                    last = tb
            busy_until.append(last)
        aof1 = dir_bytes(os.path.join(d, "redis"))
        # Redis's time by command (INFO commandstats: usec=..., the main thread's time in each).
        cmdstats = []
        for line in cli("info", "commandstats").splitlines():
            name, _, rest = line.strip().partition(":")
            if name.startswith("cmdstat_"):
                f = dict(kv.split("=", 1) for kv in rest.split(",") if "=" in kv)
                cmdstats.append((float(f.get("usec", 0)) / 1e6, int(f.get("calls", 0)), name[8:]))
        cmdstats.sort(reverse=True)
        info = {k: v for k, _, v in (l.strip().partition(":") for l in cli("info", "memory").splitlines())}
        job_hwm = hwm_mb(redis.pid)  # during the job; the image download below is a client of its own
        exr = blank_date(http(port, "GET", f"/v1/jobs/{job}/image?format=exr", timeout=600))
        api_hwm, worker_hwm = hwm_mb(api.pid), [hwm_mb(w.pid) for w in ws]
        for p in reversed(procs[1:]):  # workers log where their CPU went when they stop
            p.send_signal(signal.SIGTERM)
        for p in procs[1:]:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
        phases = [worker_phases(os.path.join(d, "logs", f"w{i}.log")) for i in range(len(ws))]
        return {
            "cpu": {n: cpu1[n] - cpu0[n] for n in cpu0}, "cmdstats": cmdstats[:6], "bench_cpu": self1 - self0, "phases": phases,
            "idle_tail": [t1 - b for b in busy_until], "wall": t1 - t0,
            "state": st["state"], "seconds": elapsed, "redis_hwm": job_hwm, "redis_hwm_fetch": hwm_mb(redis.pid),
            "api_hwm": api_hwm, "worker_hwm": worker_hwm,
            "redis_used_peak": int(info.get("used_memory_peak", "0")) / 2**20,
            "aof_growth": (aof1 - aof0) / 2**20, "exr": exr, "error": st.get("error_estimate"),
        }
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(d, ignore_errors=True)


def control(bin_dir, s):
    d = tempfile.mkdtemp(prefix="lucent-ctl-")
    try:
        path = os.path.join(d, "scene.json")
        with open(path, "w") as f:
            json.dump(s, f)
        cmd = lambda i: [os.path.join(bin_dir, "lucent"), "render", path, "-o", os.path.join(d, f"{i}.exr"),
                         "--threads", "1", "--quiet"]
        t0 = time.time()
        subprocess.run(cmd(0), check=True)
        one = time.time() - t0
        t0 = time.time()
        ps = [subprocess.Popen(cmd(i)) for i in (1, 2)]
        for p in ps:
            p.wait()
        two = time.time() - t0
        return one, two
    finally:
        shutil.rmtree(d, ignore_errors=True)


PHASES = ("render", "load", "store", "commit", "merge", "claim", "sweep", "watch")


def print_cpu(n, r):
    """Where the CPU of the run went: each process, and each worker by phase (its worker_cpu log)."""
    c = r["cpu"]
    workers = [c[f"w{i}"] for i in range(n)]
    render = sum((p or {}).get("render_s", 0) for p in r["phases"])
    total = sum(c.values()) + r["bench_cpu"]
    print(f"  CPU s during the job ({r['wall']:.1f} s wall x 2 cores = {2 * r['wall']:.1f} core-s): workers "
          + " + ".join(f"{x:.2f}" for x in workers) + f", redis {c['redis']:.2f}, api {c['api']:.2f}, "
          f"this bench {r['bench_cpu']:.2f}; total {total:.2f}, of which rendering {render:.2f} "
          f"and the farm's own {total - render:.2f} ({100 * (total - render) / max(1e-9, total):.1f} %)")
    print("  redis by command (s, calls): " + ", ".join(f"{n} {t:.2f} ({k})" for t, k, n in r["cmdstats"]))
    for i, p in enumerate(r["phases"]):
        if not p:
            print(f"  worker {i}: no worker_cpu line in its log")
            continue
        acc = sum(p.get(f"{k}_s", 0) for k in PHASES)
        print(f"  worker {i}: {int(p.get('units', 0))} units; " + ", ".join(f"{k} {p.get(k + '_s', 0):.2f}" for k in PHASES)
              + f"; other threads {workers[i] - acc:.2f} s; idle at the end {r['idle_tail'][i]:.1f} s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bin")
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--control", action="store_true")
    a = ap.parse_args()
    w, h = (int(x) for x in a.size.split("x"))
    s = scene(w, h, a.spp)
    px = w * h
    results = {}
    for n in (int(x) for x in a.workers.split(",")):
        r = run(os.path.abspath(a.bin), n, s)
        results[n] = r
        print(f"{w}x{h} {a.spp} spp, {n} worker(s) x 1 thread: {r['state']} in {r['seconds']:.1f} s; peak RSS "
              f"redis {r['redis_hwm']:.0f} MB ({r['redis_hwm_fetch']:.0f} MB after the EXR download; used_memory_peak {r['redis_used_peak']:.0f} MB; budget "
              f"{64 + 16 * px / 2**20:.0f} MB = 64 MB + 16 B/px), api {r['api_hwm']:.0f} MB, workers "
              + ", ".join(f"{x:.0f}" for x in r["worker_hwm"]) + " MB; "
              f"AOF growth {r['aof_growth']:.1f} MB vs the final image as zip EXR {len(r['exr']) / 2**20:.1f} MB "
              f"({r['aof_growth'] / max(1e-9, len(r['exr']) / 2**20):.2f}x)", flush=True)
        print_cpu(n, r)
    ns = sorted(results)
    if len(ns) >= 2:
        same = all(results[n]["exr"] == results[ns[0]]["exr"] for n in ns)
        print(f"images bitwise equal across {ns} workers: {same}")
        base = results[ns[0]]["seconds"]
        for n in ns[1:]:
            print(f"time ratio {n} vs {ns[0]} workers: {results[n]['seconds'] / base:.3f}")
    if a.control:
        one, two = control(os.path.abspath(a.bin), s)
        print(f"control: two single-thread lucent render at once {two:.1f} s vs one {one:.1f} s: {two / one / 2:.3f} "
              "(0.5 = two free cores; compare with the time ratio above)")
    sys.exit(0 if all(r["state"] == "done" for r in results.values()) else 1)


if __name__ == "__main__":
    main()
