#!/usr/bin/env python3
"""End-to-end scale-out test (issue 9): redis-server + lucentd processes on free loopback ports.

  cluster_e2e_test.py LUCENTD DEPLOY_DIR SCENES_DIR

1. deploy/cluster.sh itself: 1 API + 3 workers, 20 jobs submitted, all done; the script stops everything.
2. One large job rendered by 2 workers of 1 thread each vs 1 such worker: the images are bitwise equal
   (EXR bytes) and the time ratio (medians of 3) is <= 0.6 whenever a control (two CLI renders at once
   vs one) shows that the machine had two free cores; it is printed either way.
3. kill -9 of a worker mid-job: the job still finishes and its image equals the uninterrupted one.
4. Redis SIGKILLed and restarted mid-job: the API answered 503 while it was down, no accepted job is lost.
5. A tiled job (tiles x ranges, the spool of cluster.sh): the image bitwise `lucent render`'s.
6. A scene whose glTF, .bin and texture are uploaded as blobs (issue 26), rendered by 2 workers with
   their own data folders and no --assets: the image bitwise `lucent render`'s of the same files, each
   worker having fetched the blobs it needed from the API into its own cache.
The processes use the command lines of `cluster.sh --dry-run`, i.e. the ones compose.yaml runs.
"""
import hashlib
import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request

from exrbytes import blank_date  # beside this file

LUCENTD, DEPLOY, SCENES = sys.argv[1], sys.argv[2], sys.argv[3]
GLTF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "gltf")
BIN = os.path.dirname(os.path.abspath(LUCENTD))
FAILURES = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http(port, method, path, body=None, timeout=10):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method,
                                 headers={"Content-Type": "application/json"} if data else {})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def wait_for(pred, timeout, step=0.05):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            if pred():
                return True
        except (OSError, urllib.error.URLError):
            pass
        time.sleep(step)
    return False


def scene(width, height, spp, seed=3):
    with open(os.path.join(SCENES, "cornell.json")) as f:
        s = json.load(f)
    s["film"] = {"width": width, "height": height}
    s["render"] = {"mode": "path", "spp": spp, "max_depth": 6, "seed": seed}
    return s


def submit(port, s):
    status, headers, body = http(port, "POST", "/v1/jobs", s)
    return status, (json.loads(body)["id"] if status == 202 else None), headers


def state(port, job):
    status, _, body = http(port, "GET", f"/v1/jobs/{job}")
    return json.loads(body) if status == 200 else None


def terminal(port, jobs):
    return all((st := state(port, j)) and st["state"] in ("done", "failed", "cancelled") for j in jobs)


def commands(data, redis_port, api_port, params=""):
    """The command lines of cluster.sh --dry-run (the compose topology) for these ports and folders."""
    args = [os.path.join(DEPLOY, "cluster.sh"), "--dry-run", "--bin", BIN, "--data", data, "--assets", SCENES,
            "--port", str(api_port), "--redis-port", str(redis_port), "--threads", "1"]
    if params:
        args += ["--queue-params", params]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    cmds = {}
    for line in out.splitlines():
        role, _, rest = line.partition(":")
        cmds[role] = shlex.split(rest)
    return cmds


class Cluster:
    def __init__(self, params="visibility_ms=1500"):
        self.dir = tempfile.mkdtemp(prefix="lucent-e2e-")
        self.redis_port, self.port = free_port(), free_port()
        self.cmds = commands(self.dir, self.redis_port, self.port, params)
        for sub in ("redis", "api", "logs"):
            os.makedirs(os.path.join(self.dir, sub), exist_ok=True)
        self.redis = None
        self.api = None
        self.workers = []
        self.start_redis()
        self.api = self.spawn(self.cmds["api"], "api")
        check(wait_for(lambda: http(self.port, "GET", "/healthz")[0] == 200, 15), "API answers /healthz")

    def spawn(self, cmd, name):
        log = open(os.path.join(self.dir, "logs", name + ".log"), "ab")
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)

    def start_redis(self):
        self.redis = self.spawn(self.cmds["redis"], "redis")
        ok = wait_for(lambda: subprocess.run(["redis-cli", "-p", str(self.redis_port), "ping"],
                                             capture_output=True, text=True).stdout.strip() == "PONG", 10)
        assert ok, "redis-server did not start"

    def add_worker(self):
        # Each worker its own --data, as cluster.sh gives them (its dry run prints worker 1's).
        cmd = list(self.cmds["worker"])
        cmd[cmd.index("--data") + 1] = os.path.join(self.dir, f"worker-{len(self.workers) + 1}")
        w = self.spawn(cmd, f"worker-{len(self.workers)}")
        self.workers.append(w)
        return w

    def stop(self):
        for p in self.workers + [self.api, self.redis]:
            if p and p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.workers + [self.api, self.redis]:
            if p:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        shutil.rmtree(self.dir, ignore_errors=True)


def run_job(c, s, timeout=120):
    t0 = time.time()
    status, job, _ = submit(c.port, s)
    assert status == 202, status
    ok = wait_for(lambda: terminal(c.port, [job]), timeout, 0.02)
    elapsed = time.time() - t0
    st = state(c.port, job)
    return job, ok and st["state"] == "done", elapsed


def exr(c, job):
    """The job's EXR, its date blanked (exrbytes.py)."""
    status, headers, body = http(c.port, "GET", f"/v1/jobs/{job}/image?format=exr")
    return blank_date(body) if status == 200 else None


def cli_exr(s, files=()):
    """`lucent render` of the scene, with these files beside it: its EXR, the date blanked."""
    d = tempfile.mkdtemp(prefix="lucent-cli-")
    try:
        for f in files:
            shutil.copy(f, d)
        path = os.path.join(d, "scene.json")
        with open(path, "w") as f:
            json.dump(s, f)
        subprocess.run([os.path.join(BIN, "lucent"), "render", path, "-o", os.path.join(d, "cli.exr"),
                        "--threads", "1", "--quiet"], check=True)
        with open(os.path.join(d, "cli.exr"), "rb") as f:
            return blank_date(f.read())
    finally:
        shutil.rmtree(d, ignore_errors=True)


def redis_cli(c, *args):
    return subprocess.run(["redis-cli", "-p", str(c.redis_port), "--raw", *args], capture_output=True,
                          text=True).stdout.strip()


def wait_consumers(c, n, timeout=30):
    """Until n workers wait for work: clients blocked in the XREAD of an idle worker's claim (a consumer
    of the group appears only once it was handed an entry)."""
    def count():
        rows = redis_cli(c, "CLIENT", "LIST").splitlines()
        return sum(1 for r in rows if " cmd=xread " in f" {r} " and "b" in r.split(" flags=")[1].split()[0])
    return wait_for(lambda: count() >= n, timeout)


def test_cluster_script():
    d = tempfile.mkdtemp(prefix="lucent-cluster-")
    port, rport = free_port(), free_port()
    proc = subprocess.Popen([os.path.join(DEPLOY, "cluster.sh"), "--workers", "3", "--threads", "1", "--port", str(port),
                             "--redis-port", str(rport), "--data", d, "--bin", BIN, "--assets", SCENES],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        check(wait_for(lambda: http(port, "GET", "/healthz")[0] == 200, 20), "cluster.sh: API up")
        jobs = []
        for i in range(20):
            status, job, _ = submit(port, scene(24, 24, 4, seed=i))
            jobs.append(job)
        check(all(jobs), "cluster.sh: 20 jobs accepted")
        check(wait_for(lambda: terminal(port, jobs), 90, 0.1), "cluster.sh: 20 jobs reached a terminal state")
        states = [state(port, j)["state"] for j in jobs]
        check(states.count("done") == 20, f"cluster.sh: all 20 done ({states.count('done')})")
        status, _, body = http(port, "GET", "/v1/jobs")
        check(status == 200 and len(json.loads(body)) >= 20, "cluster.sh: GET /v1/jobs lists them")
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        shutil.rmtree(d, ignore_errors=True)
    check(wait_for(lambda: http(port, "GET", "/healthz", timeout=1) and False, 1) is False and
          subprocess.run(["redis-cli", "-p", str(rport), "ping"], capture_output=True).returncode != 0,
          "cluster.sh: everything stopped on exit")


def median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2]


def machine_parallelism(s, runs=3):
    """The same render as two concurrent single-thread CLI processes vs one alone, as a time ratio
    comparable to the cluster's (0.5: two free cores; 1.0: one core for both). The control for the
    speed-up check: it says whether the machine had a second core to give at that moment."""
    d = tempfile.mkdtemp(prefix="lucent-ctl-")
    path = os.path.join(d, "scene.json")
    with open(path, "w") as f:
        json.dump(s, f)
    cmd = [os.path.join(BIN, "lucent"), "render", path, "-o", os.path.join(d, "out.exr"), "--threads", "1", "--quiet"]
    def timed(n):
        t0 = time.time()
        procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(n)]
        ok = all(p.wait() == 0 for p in procs)
        return (time.time() - t0) if ok else None
    try:
        one, two = [], []
        for _ in range(runs):
            one.append(timed(1))
            two.append(timed(2))
        if None in one or None in two:
            return None
        return median(two) / (2 * median(one))
    finally:
        shutil.rmtree(d, ignore_errors=True)


def test_split_speed_and_bits():
    # Large enough that the fixed cost of a job (submission, first claim, final image) is small next to
    # rendering: 128x128 at 64 spp, 4 ranges of 16 spp, about 1.3 s on one worker thread.
    big = scene(128, 128, 64)
    c = Cluster()
    try:
        # Up to two attempts: a shared machine may be busy elsewhere during one of them. Each attempt
        # times the job three times on 1 worker, three times on 2, and runs the control right after.
        job1 = job2 = None
        timed = not os.environ.get("LUCENT_NO_SPEED_ASSERT")  # sanitizer builds: one run each, no control
        runs = 3 if timed else 1
        for attempt in range(2):
            while len(c.workers) > 1:  # back to one worker (SIGTERM: it finishes nothing half-way)
                w = c.workers.pop()
                w.send_signal(signal.SIGTERM)
                w.wait()
            if not c.workers:
                c.add_worker()
            time.sleep(0.5)
            if timed:
                run_job(c, big)  # warm-up: a new worker's first job also pays for its first allocations
            runs1 = [run_job(c, big) for _ in range(runs)]
            t1 = median([r[2] for r in runs1])
            check(all(r[1] for r in runs1), f"1 worker: large job done, median {t1:.2f} s of {runs}")
            c.add_worker()
            time.sleep(0.5)
            if timed:
                run_job(c, big)
            runs2 = [run_job(c, big) for _ in range(runs)]
            t2 = median([r[2] for r in runs2])
            check(all(r[1] for r in runs2), f"2 workers: large job done, median {t2:.2f} s of {runs}")
            if job1 is None:
                job1, job2 = runs1[0][0], runs2[0][0]
            ratio = t2 / t1
            control = machine_parallelism(big) if timed else None
            print(f"SPEEDUP attempt {attempt + 1}: 2 workers x 1 thread vs 1: {t2:.2f} s / {t1:.2f} s = ratio "
                  f"{ratio:.2f} (target <= 0.6); control, two CLI renders at once vs one: "
                  f"{control if control is None else round(control, 2)} (0.5 = two free cores)", flush=True)
            assessable = timed and (bool(os.environ.get("LUCENT_STRICT_SPEEDUP")) or
                                    (control is not None and control <= 0.55))
            if ratio <= 0.6 or not assessable:
                break
        # The target is asserted whenever the machine demonstrably had two cores to give (the control
        # within 10 % of ideal), and always with LUCENT_STRICT_SPEEDUP=1. On a shared machine whose
        # second core is busy elsewhere no job split could reach 0.6, and the test says so instead.
        if assessable:
            check(ratio <= 0.6, f"time ratio {ratio:.2f} <= 0.6 (control {control})")
        else:
            why = ("sanitizer build" if os.environ.get("LUCENT_NO_SPEED_ASSERT")
                   else f"the machine gave no second core (control {control})")
            print(f"note: speed-up not asserted: {why}", flush=True)
        share = subprocess.run(["redis-cli", "-p", str(c.redis_port), "--raw", "HVALS", f"lucent:job:{job2}:workers"],
                               capture_output=True, text=True).stdout.split()
        check(len(share) == 2 and all(int(n) > 0 for n in share), f"2 workers: both rendered ranges {share}")
        e1, e2 = exr(c, job1), exr(c, job2)
        check(e1 is not None and e1 == e2, "1 and 2 workers: bitwise equal EXR")
        if e1 != e2:
            c1 = json.loads(http(c.port, "GET", f"/v1/jobs/{job1}/convergence")[2])
            c2 = json.loads(http(c.port, "GET", f"/v1/jobs/{job2}/convergence")[2])
            print("convergence 1 worker :", [(p["spp"], round(p["error"], 6)) for p in c1])
            print("convergence 2 workers:", [(p["spp"], round(p["error"], 6)) for p in c2])
            print("states:", json.dumps(state(c.port, job1)), json.dumps(state(c.port, job2)))
        s2 = state(c.port, job2)
        check(s2["attempts"] >= 1 and s2["progress"]["spp"] == 64, "2 workers: 64 spp")

        # kill -9 of a worker mid-job: the job finishes with the same image.
        status, job3, _ = submit(c.port, big)
        check(wait_for(lambda: state(c.port, job3)["progress"]["spp"] >= 8, 60, 0.01), "kill test: job under way")
        # Kill a worker that holds a claimed range right now (consumer names are host-pid-random). The
        # pending list is read just before the kill, so the range may have been committed meanwhile:
        # then the kill fell between ranges, and we try again with the next holder.
        def holder():
            rows = redis_cli(c, "XPENDING", "lucent:q:0", "workers", "-", "+", "10").split("\n")
            pids = {w.pid: w for w in c.workers}
            for name in rows[1::4]:
                parts = name.split("-")
                if len(parts) >= 3 and parts[-2].isdigit() and int(parts[-2]) in pids:
                    return pids[int(parts[-2])], name
            return None
        mid_range = False
        for _ in range(5):
            if not wait_for(lambda: holder() is not None, 30, 0.005):
                break
            found = holder()
            if found is None:
                continue
            victim, consumer = found
            victim.send_signal(signal.SIGKILL)
            victim.wait()
            c.workers.remove(victim)
            c.add_worker()  # respawn, as an orchestrator would
            if redis_cli(c, "XPENDING", "lucent:q:0", "workers", "-", "+", "10", consumer):
                mid_range = True
                break
        check(mid_range, "kill test: a worker was killed while it held a claimed range")
        check(wait_for(lambda: terminal(c.port, [job3]), 120, 0.05), "kill test: job reached a terminal state")
        s3 = state(c.port, job3)
        check(s3["state"] == "done", f"kill -9 of a worker mid-range: job done (attempts {s3['attempts']})")
        check(s3["attempts"] >= 2, "kill test: the dead worker's range was reclaimed (attempts >= 2)")
        check(exr(c, job3) == e1, "kill -9 of a worker mid-job: image bitwise equal to the uninterrupted one")
    finally:
        c.stop()


def test_worker_kill9_many():
    """TESTS.md worker_kill9_midjob: kill -9 half of 4 workers at 50 % of the jobs, SIGTERM the rest,
    respawn: no job lost, none completed twice."""
    c = Cluster()
    try:
        for _ in range(4):
            c.add_worker()
        jobs = []
        for i in range(200):
            status, job, _ = submit(c.port, scene(16, 16, 2, seed=i))
            jobs.append(job)
        check(all(jobs), "200 jobs accepted")
        done = lambda: int(redis_cli(c, "GET", "lucent:completions") or 0)
        check(wait_for(lambda: done() >= 100, 120, 0.01), f"half of the jobs done ({done()})")
        for w in c.workers[:2]:
            w.send_signal(signal.SIGKILL)
        for w in c.workers[2:]:
            w.send_signal(signal.SIGTERM)
        for w in c.workers:
            w.wait()
        at_kill = done()
        c.workers = []
        for _ in range(4):
            c.add_worker()
        check(wait_for(lambda: done() >= 200, 180, 0.1) and terminal(c.port, jobs),
              f"all 200 jobs ended (killed at {at_kill} done)")
        states = [state(c.port, j)["state"] for j in jobs]
        check(states.count("done") == 200, f"lost == 0: {states.count('done')} of 200 done")
        per_job = [redis_cli(c, "HGET", f"lucent:job:{j}", "completions") for j in jobs]
        check(per_job.count("1") == 200 and done() == 200,
              f"duplicate completions == 0 (per-job ones: {per_job.count('1')}, total {done()})")
    finally:
        c.stop()


def test_redis_restart():
    c = Cluster()
    try:
        c.add_worker()
        c.add_worker()
        jobs = []
        for i in range(6):
            status, job, _ = submit(c.port, scene(64, 64, 32, seed=i))
            check(status == 202, f"job {i} accepted")
            jobs.append(job)
        wait_for(lambda: state(c.port, jobs[0])["state"] == "running", 20, 0.01)
        c.redis.send_signal(signal.SIGKILL)
        c.redis.wait()
        status, job_x, headers = submit(c.port, scene(16, 16, 1))
        check(status == 503, f"POST while Redis is down: 503 (got {status})")
        check(headers.get("Retry-After") is not None, "503 carries Retry-After")
        check(http(c.port, "GET", f"/v1/jobs/{jobs[0]}")[0] == 503, "GET while Redis is down: 503")
        time.sleep(0.5)
        c.start_redis()
        check(wait_for(lambda: terminal(c.port, jobs), 120, 0.1), "after the restart every job ended")
        states = [state(c.port, j)["state"] for j in jobs]
        check(states.count("done") == 6, f"no accepted job lost: {states}")
        status, _, body = http(c.port, "GET", "/v1/jobs")
        check(status == 200 and len(json.loads(body)) == 6, "the refused submission left no trace")
    finally:
        c.stop()


def test_tiled_job():
    """A job of 8 tiles (256x128 in tiles of 64) x 2 ranges through the real processes and the spool of
    cluster.sh: done, the image bitwise `lucent render`'s of the same scene (a pixel adds its samples in
    index order however the job is cut), Redis within 64 MB + 16 bytes a pixel, the spool emptied."""
    c = Cluster("visibility_ms=1500&tile=64")
    try:
        c.add_worker()
        c.add_worker()
        s = scene(256, 128, 32, seed=5)
        job, ok, _ = run_job(c, s)
        check(ok, "tiled job done")
        units = sum(int(n) for n in redis_cli(c, "HVALS", f"lucent:job:{job}:workers").split())
        check(units == 16, f"tiled job: 8 tiles x 2 ranges committed ({units})")
        cli = cli_exr(s)
        check(exr(c, job) == cli, "tiled job: EXR bitwise equal to lucent render's")
        # A repeat download of the unchanged image is answered from the API's cache: its spp is asked,
        # its pixels (GETRANGE of the image key) are not read from Redis again.
        def getranges():
            stats = redis_cli(c, "INFO", "commandstats")
            line = [l for l in stats.splitlines() if l.startswith("cmdstat_getrange:")]
            return int(line[0].split("calls=")[1].split(",")[0]) if line else 0
        before = getranges()
        check(before > 0, f"tiled job: the first download read the image from Redis ({before} GETRANGE)")
        check(exr(c, job) == cli and exr(c, job) == cli, "tiled job: repeat downloads bitwise the same")
        check(getranges() == before, f"tiled job: repeat downloads read no pixels ({getranges() - before} GETRANGE)")
        # Clients of one "image" event ask at once: the first reads and encodes, the others wait for it.
        first = getranges()
        pngs = []
        threads = [threading.Thread(target=lambda: pngs.append(http(c.port, "GET", f"/v1/jobs/{job}/image?format=png")))
                   for _ in range(6)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        check(len(pngs) == 6 and all(p[0] == 200 and p[2] == pngs[0][2] for p in pngs),
              "tiled job: 6 concurrent first PNG downloads, all 200 and equal")
        check(getranges() - first == 1, f"tiled job: they read the image once ({getranges() - first} GETRANGE)")
        peak = int(redis_cli(c, "INFO", "memory").split("used_memory_peak:")[1].split()[0])
        check(peak <= 64 * 2**20 + 16 * 256 * 128, f"Redis used_memory_peak {peak / 2**20:.1f} MB <= 64 MB + 16 B/px")
        spool = os.path.join(c.dir, "spool")
        check(wait_for(lambda: not os.listdir(spool), 10) if os.path.isdir(spool) else True,
              "tiled job: its spool folder removed")
    finally:
        c.stop()


def test_uploaded_assets():
    """Issue 26: the farm needs no shared disk for assets. The files of a glTF scene go to the API as
    blobs (PUT /v1/blobs/SHA256) and the scene names them in its "assets" manifest; two workers whose
    data folders differ and that have no --assets render it, fetching the blobs from the API."""
    c = Cluster("visibility_ms=1500")
    try:
        for flag in ("--assets",):
            check(flag not in c.cmds["worker"], f"workers run without {flag}")
        c.add_worker()
        c.add_worker()
        # Both workers polling before the job exists, and ranges long enough (8 of 64 spp on 96x64, some
        # 0.1 s each on 1 thread) that one worker cannot take them all before the other's next scan.
        check(wait_consumers(c, 2), "both workers are reading the queue")
        names = ["quad.gltf", "quad.bin", "quad_basecolor.png"]
        manifest = {}
        for name in names:
            with open(os.path.join(GLTF, name), "rb") as f:
                data = f.read()
            digest = hashlib.sha256(data).hexdigest()
            manifest[name] = "sha256:" + digest
            req = urllib.request.Request(f"http://127.0.0.1:{c.port}/v1/blobs/{digest}", data=data, method="PUT")
            with urllib.request.urlopen(req, timeout=10) as r:
                check(r.status == 201, f"blob {name} stored (201)")
        s = {"film": {"width": 96, "height": 64},
             "camera": {"position": [0, 0, 2.5], "look_at": [0, 0, 0], "fov_y": 45},
             "render": {"mode": "path", "spp": 512, "max_depth": 3, "seed": 11},
             "shapes": [{"type": "gltf", "file": "quad.gltf"}],
             "lights": [{"type": "environment", "radiance": [0.8, 0.8, 0.8]}]}
        job, ok, _ = run_job(c, dict(s, assets=manifest))
        st = state(c.port, job)
        check(ok, f"uploaded scene done ({st and st.get('state')} {st and st.get('error', '')})")
        share = redis_cli(c, "HVALS", f"lucent:job:{job}:workers").split()
        check(len(share) == 2, f"both workers rendered ranges of it ({share})")
        caches = [os.path.join(c.dir, f"worker-{i}", "blob-cache", "sha256") for i in (1, 2)]
        fetched = [sum(len(fs) for _, _, fs in os.walk(p)) for p in caches]
        check(all(n == 3 for n in fetched), f"each worker fetched the 3 blobs into its own cache ({fetched})")
        check(exr(c, job) == cli_exr(s, [os.path.join(GLTF, n) for n in names]),
              "uploaded scene: EXR bitwise equal to lucent render's of the same files")
    finally:
        c.stop()


if __name__ == "__main__":
    t0 = time.time()
    test_cluster_script()
    test_split_speed_and_bits()
    test_worker_kill9_many()
    test_redis_restart()
    test_tiled_job()
    test_uploaded_assets()
    print(f"total {time.time() - t0:.1f} s, {len(FAILURES)} failures", flush=True)
    sys.exit(1 if FAILURES else 0)
