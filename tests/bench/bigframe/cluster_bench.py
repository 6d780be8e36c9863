#!/usr/bin/env python3
"""Big frames on the Redis cluster (issue 15): one Cornell box job on redis + 1 API + N workers of one
thread each (the command lines of deploy/cluster.sh --dry-run, spool on), for each N given.

  tests/bench/bigframe/cluster_bench.py BIN_DIR [--size 1920x1080] [--spp 64] [--workers 1,2] [--control]
                                               [--repeat N] [--units]

Prints per run: the job's time (its record's created_at to finished_at), peak RSS (VmHWM) of Redis, the API and each worker,
Redis's own used_memory_peak, the append-only file's growth during the job next to the size of the
final image as a zip-compressed float EXR (one compressed frame), and whether the images of the runs are
bitwise equal (EXR pixels and header, the encoding date aside). --control also times two single-thread
`lucent render` processes at once against one (0.5: the machine had two free cores). Memory and AOF
figures do not depend on the machine's load; times do (run those on a quiet machine). CPU seconds
(user + sys from /proc) of every process during the job, each worker's by phase (the worker_cpu line it
logs at exit) and the idle tail (how long before the end each worker stopped rendering) show the farm's
own work apart from rendering on a loaded machine too, and the machine's CPU outside the job (other
processes, steal) says how quiet it was. --control also runs bench_units (BIN_DIR/bench_units): the farm's
own units, alone and two processes at once, the control that shares the workers' workload.
--repeat N runs N rounds (the worker counts, then the controls; every other round in reverse order) and
prints medians: this host's per-core speed moves by 10-20 % within minutes, which single runs minutes
apart cannot tell from a cost of the farm. --units has the workers log every unit they render: how many
were rendered more than once (duplicated work hidden by identical bits), and each unit's render CPU
against the first run's same unit, by quarter of the run (drift shows as quarters that differ).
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


def unit_lines(log_path):
    """The unit_rendered lines a worker logs at --log-level debug (one per unit it rendered)."""
    units = []
    try:
        with open(log_path, errors="replace") as f:
            for line in f:
                if '"unit_rendered"' in line:
                    try:
                        units.append(json.loads(line))
                    except ValueError:
                        pass
    except OSError:
        pass
    return units


def machine_cpu():
    """(busy, steal) CPU seconds of the whole machine so far (/proc/stat): what every process used, and
    what the hypervisor gave to others while this guest wanted to run."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (v[0] + v[1] + v[2] + v[5] + v[6]) / TICK, (v[7] if len(v) > 7 else 0) / TICK


def dir_bytes(d):
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs)


def scene(w, h, spp):
    with open(os.path.join(ROOT, "scenes", "cornell.json")) as f:
        s = json.load(f)
    s["film"] = {"width": w, "height": h}
    s["render"]["spp"] = spp
    return s


def run(bin_dir, workers, s, units=False):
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
        wcmd = cmds["worker"] + (["--log-level", "debug"] if units else [])
        ws = [subprocess.Popen(wcmd, stdout=log(f"w{i}"), stderr=subprocess.STDOUT) for i in range(workers)]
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
        mach0 = machine_cpu()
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
        mach1 = machine_cpu()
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
        unit_log = [u for i in range(len(ws)) for u in unit_lines(os.path.join(d, "logs", f"w{i}.log"))]
        return {
            "cpu": {n: cpu1[n] - cpu0[n] for n in cpu0}, "cmdstats": cmdstats[:6], "bench_cpu": self1 - self0, "phases": phases, "units": unit_log,
            "machine_busy": mach1[0] - mach0[0], "steal": mach1[1] - mach0[1],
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


def units_control(bin_dir, w, h, spp):
    """The two-process control with the farm's own workload (bench_units: one worker's units without the
    farm, alone and then as two processes at once): ns of render CPU a sample, or None without the tool."""
    exe = os.path.join(bin_dir, "bench_units")
    if not os.path.exists(exe):
        return None
    rng = min(spp, 16)
    out = subprocess.run([exe, "--size", f"{w}x{h}", "--spp", str(rng), "--range", str(rng), "--mode", "tiles",
                          "--rounds", "1"], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("round 1 tiles:"):
            alone = float(line.split("alone ")[1].split(" ns")[0])
            pair = line.split("pair ")[1].split(" ns")[0].split(" + ")
            return alone, [float(x) for x in pair]
    return None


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
    print(f"  the machine meanwhile: {r['machine_busy']:.1f} CPU-s busy in all, of which other processes "
          f"{max(0.0, r['machine_busy'] - total):.1f} (kernel threads and everything outside this job; a quiet "
          f"machine: ~0), steal {r['steal']:.1f} s")
    print("  redis by command (s, calls): " + ", ".join(f"{n} {t:.2f} ({k})" for t, k, n in r["cmdstats"]))
    for i, p in enumerate(r["phases"]):
        if not p:
            print(f"  worker {i}: no worker_cpu line in its log")
            continue
        acc = sum(p.get(f"{k}_s", 0) for k in PHASES)
        print(f"  worker {i}: {int(p.get('units', 0))} units; " + ", ".join(f"{k} {p.get(k + '_s', 0):.2f}" for k in PHASES)
              + f"; other threads {workers[i] - acc:.2f} s; idle at the end {r['idle_tail'][i]:.1f} s")


def print_units(r, base=None):
    """Each unit's renders (from the workers' unit_rendered lines): how many units were rendered more than
    once, and their rendering CPU against the same units of `base` (an earlier run of the same job)."""
    us = r["units"]
    if not us:
        print("  units: no unit_rendered lines (workers at --log-level debug?)")
        return
    key = lambda u: (u["tile"], u["first"])
    renders = {}
    for u in us:
        renders.setdefault(key(u), []).append(u)
    again = sum(1 for v in renders.values() if len(v) > 1)
    results = {}
    for u in us:
        results[u["result"]] = results.get(u["result"], 0) + 1
    cpu = sorted(u["render_cpu_s"] for u in us)
    wall = sum(u["render_wall_s"] for u in us)
    print(f"  units: {len(us)} renders of {len(renders)} units ({again} rendered more than once; "
          + ", ".join(f"{k} {v}" for k, v in sorted(results.items())) + f"); render CPU {sum(cpu):.2f} s "
          f"(median {cpu[len(cpu) // 2]:.3f} s a unit; of it in the kernel {sum(u.get('render_sys_s', 0) for u in us):.2f} s, "
          f"{sum(u.get('render_minflt', 0) for u in us)} page faults), wall {wall:.2f} s (CPU/wall "
          f"{sum(cpu) / max(1e-9, wall):.3f}; {sum(u.get('render_nivcsw', 0) for u in us)} preemptions, "
          f"{sum(u.get('render_nvcsw', 0) for u in us)} waits)")
    if base and base["units"]:
        b = {key(u): u["render_cpu_s"] for u in base["units"]}
        done = sorted((u for u in us if key(u) in b and b[key(u)] > 0), key=lambda u: u["ts"])
        ratios = sorted(u["render_cpu_s"] / b[key(u)] for u in done)
        if ratios:
            # By quarter of the run (units in the order they finished): a cost of concurrency is the same
            # in every quarter; a host whose speed drifts shows as quarters that differ.
            q = [done[i * len(done) // 4:(i + 1) * len(done) // 4] for i in range(4)]
            qm = [median([u["render_cpu_s"] / b[key(u)] for u in part]) for part in q if part]
            print(f"  render CPU per unit against the first run's same unit: median {ratios[len(ratios) // 2]:.3f}, "
                  f"quartiles {ratios[len(ratios) // 4]:.3f} / {ratios[3 * len(ratios) // 4]:.3f}; by quarter of "
                  "the run " + " / ".join(f"{x:.3f}" for x in qm))


def median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2] if len(xs) % 2 else 0.5 * (xs[len(xs) // 2 - 1] + xs[len(xs) // 2])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bin")
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--control", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="rounds of (each worker count, then the control): medians cancel the host's drift")
    ap.add_argument("--units", action="store_true",
                    help="workers log each unit (--log-level debug): renders per unit, CPU per unit")
    ap.add_argument("--units-out", help="with --units: append every unit line (JSON, with its run) to this file")
    a = ap.parse_args()
    w, h = (int(x) for x in a.size.split("x"))
    s = scene(w, h, a.spp)
    px = w * h
    counts = [int(x) for x in a.workers.split(",")]
    rounds = []
    first = None
    for k in range(a.repeat):
        results = {}
        tag = f" [round {k + 1}/{a.repeat}]" if a.repeat > 1 else ""
        # ABBA: every other round runs the worker counts in reverse, so that a host speed drifting
        # steadily through the rounds weighs on each count alike.
        for n in (counts if k % 2 == 0 else counts[::-1]):
            r = run(os.path.abspath(a.bin), n, s, a.units)
            results[n] = r
            print(f"{w}x{h} {a.spp} spp, {n} worker(s) x 1 thread{tag}: {r['state']} in {r['seconds']:.1f} s; peak RSS "
                  f"redis {r['redis_hwm']:.0f} MB ({r['redis_hwm_fetch']:.0f} MB after the EXR download; used_memory_peak {r['redis_used_peak']:.0f} MB; budget "
                  f"{64 + 16 * px / 2**20:.0f} MB = 64 MB + 16 B/px), api {r['api_hwm']:.0f} MB, workers "
                  + ", ".join(f"{x:.0f}" for x in r["worker_hwm"]) + " MB; "
                  f"AOF growth {r['aof_growth']:.1f} MB vs the final image as zip EXR {len(r['exr']) / 2**20:.1f} MB "
                  f"({r['aof_growth'] / max(1e-9, len(r['exr']) / 2**20):.2f}x)", flush=True)
            print_cpu(n, r)
            if a.units:
                print_units(r, first)
                if a.units_out:
                    with open(a.units_out, "a") as f:
                        for u in r["units"]:
                            f.write(json.dumps(dict(u, run=f"{k + 1}:{n}")) + "\n")
                first = first or r
            sys.stdout.flush()
        ns = sorted(results)
        if len(ns) >= 2:
            same = all(results[n]["exr"] == results[ns[0]]["exr"] for n in ns)
            print(f"images bitwise equal across {ns} workers{tag}: {same}")
            base = results[ns[0]]["seconds"]
            for n in ns[1:]:
                print(f"time ratio {n} vs {ns[0]} workers{tag}: {results[n]['seconds'] / base:.3f}")
        ctl = None
        if a.control:
            one, two = control(os.path.abspath(a.bin), s)
            ctl = (one, two)
            print(f"control{tag}: two single-thread lucent render at once {two:.1f} s vs one {one:.1f} s: {two / one / 2:.3f} "
                  "(0.5 = two free cores; compare with the time ratio above)")
            u = units_control(os.path.abspath(a.bin), w, h, a.spp)
            if u:
                alone, pair = u
                print(f"control with the farm's units{tag} (bench_units, {min(a.spp, 16)} spp, tiles of 256 px): render CPU "
                      f"a sample alone {alone:.1f} ns, two processes at once " + " + ".join(f"{x:.1f}" for x in pair)
                      + f" ns ({100 * (sum(pair) / len(pair) / alone - 1):+.1f} %: what a busy neighbour core costs the "
                      "units; compare with the workers' render CPU above)")
        sys.stdout.flush()
        rounds.append((results, ctl))
    if a.repeat > 1:
        ns = sorted(counts)
        same = all(res[n]["exr"] == rounds[0][0][ns[0]]["exr"] for res, _ in rounds for n in ns)
        print(f"over {a.repeat} interleaved rounds: images bitwise equal across every run: {same}")
        for n in ns:
            print(f"  {n} worker(s): median {median([res[n]['seconds'] for res, _ in rounds]):.1f} s ("
                  + ", ".join(f"{res[n]['seconds']:.1f}" for res, _ in rounds) + ")")
        for n in ns[1:]:
            per = [res[n]["seconds"] / res[ns[0]]["seconds"] for res, _ in rounds]
            print(f"  time ratio {n} vs {ns[0]} workers: median of the rounds' ratios {median(per):.3f} ("
                  + ", ".join(f"{x:.3f}" for x in per) + "), ratio of the medians "
                  f"{median([res[n]['seconds'] for res, _ in rounds]) / median([res[ns[0]]['seconds'] for res, _ in rounds]):.3f}")
        if a.control:
            per = [two / one / 2 for _, (one, two) in rounds]
            print(f"  control: median {median(per):.3f} (" + ", ".join(f"{x:.3f}" for x in per) + ")")
    ok = all(r["state"] == "done" for res, _ in rounds for r in res.values())
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
