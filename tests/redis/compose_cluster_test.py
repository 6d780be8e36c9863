#!/usr/bin/env python3
"""deploy/compose.yaml (scale-out services) and deploy/cluster.sh describe the same topology.

  compose_cluster_test.py DEPLOY_DIR

This machine has no Docker engine, so the compose file is checked structurally: the redis, api and
worker services exist with their volume, health checks and dependencies, the workers are replicated
as many times as cluster.sh starts workers, and each service's command is the command line cluster.sh
runs (`cluster.sh --dry-run`), up to addresses and paths.
"""
import re
import shlex
import subprocess
import sys

import yaml  # Debian python3-yaml (deploy/deps.sh)

DEPLOY = sys.argv[1]
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


PATH_FLAGS = {"--data", "--dir", "--assets", "--logfile"}
URL_FLAGS = {"--api-url"}
HOSTS = {"redis", "0.0.0.0", "127.0.0.1", "localhost"}


def normalize(cmd):
    """Flags and values with hosts and folders abstracted (they differ between containers and local
    processes by design); the binary by its name."""
    out = []
    prev = None
    for i, a in enumerate(cmd):
        a = str(a)
        if i == 0:
            a = a.rsplit("/", 1)[-1]
        elif prev in PATH_FLAGS:
            a = "<path>"
        elif prev in ("--host", "--bind") and a in HOSTS:
            a = "<host>"
        elif prev in URL_FLAGS and a.startswith("http://"):
            a = "http://<host>:" + a.rsplit(":", 1)[-1]
        elif a.startswith("redis://"):
            hostport = a[len("redis://"):].split("?")[0]
            host, _, port = hostport.partition(":")
            query = re.sub(r"spool=[^&]*", "spool=<path>", a[len("redis://") + len(hostport):])
            a = "redis://<host>:" + (port or "6379") + query
        out.append(a)
        prev = a if a.startswith("--") else None
    return out


with open(f"{DEPLOY}/compose.yaml") as f:
    compose = yaml.safe_load(f)
services = compose.get("services", {})
dry = subprocess.run([f"{DEPLOY}/cluster.sh", "--dry-run"], check=True, capture_output=True, text=True).stdout
local = {}
for line in dry.splitlines():
    role, _, rest = line.partition(":")
    local[role] = rest.strip()

for name in ("redis", "api", "worker"):
    check(name in services, f"compose has a '{name}' service")
if failures:
    sys.exit(1)

for name in ("redis", "api", "worker"):
    cmd = services[name].get("command")
    check(isinstance(cmd, list), f"{name}: command is an exec-form list")
    if name != "redis" and cmd and str(cmd[0]).startswith("--"):
        cmd = ["lucentd"] + cmd  # arguments to the image's entrypoint (deploy/Dockerfile: lucentd)
    a, b = normalize(cmd), normalize(shlex.split(local[name]))
    check(a == b, f"{name}: compose command == cluster.sh command\n       compose: {a}\n       cluster: {b}")

# Tiled jobs: the workers share the spool folder of the queue URL through a volume.
wcmd = [str(x) for x in services["worker"]["command"]]
spool = re.search(r"spool=([^&]*)", wcmd[wcmd.index("--queue") + 1])
check(spool is not None, "worker: the queue URL names a spool folder")
if spool:
    mounts = [str(v).split(":")[1] for v in services["worker"].get("volumes", []) if ":" in str(v)]
    check(any(spool.group(1) == m.rstrip("/") or spool.group(1).startswith(m.rstrip("/") + "/") for m in mounts),
          f"worker: spool {spool.group(1)} is on a volume ({mounts})")

# The farm needs no shared disk for assets (issue 26): workers have no assets folder and no volume at
# their --data (each container's own), and fetch the jobs' blobs from the API.
check("--assets" not in wcmd, "worker: no --assets")
wdata = wcmd[wcmd.index("--data") + 1]
wmounts = [str(v).split(":")[1] for v in services["worker"].get("volumes", []) if ":" in str(v)]
check(not any(wdata == m or wdata.startswith(m.rstrip("/") + "/") for m in wmounts),
      f"worker: --data {wdata} is its own, not on a volume the workers share ({wmounts})")
api_url = wcmd[wcmd.index("--api-url") + 1] if "--api-url" in wcmd else ""
check(api_url == "http://api:" + [str(x) for x in services["api"]["command"]][
    [str(x) for x in services["api"]["command"]].index("--port") + 1], f"worker: --api-url {api_url} is the api service")
local_worker = shlex.split(local["worker"])
check("--assets" not in local_worker and "--api-url" in local_worker, "cluster.sh: workers fetch blobs, no --assets")

replicas = services["worker"].get("deploy", {}).get("replicas")
check(replicas == int(local["replicas"]), f"worker replicas {replicas} == cluster.sh default {local['replicas']}")

redis_cmd = [str(x) for x in services["redis"]["command"]]
check("--appendonly" in redis_cmd and redis_cmd[redis_cmd.index("--appendonly") + 1] == "yes",
      "redis: AOF on (a restart keeps every accepted job)")
check("--appendfsync" in redis_cmd and redis_cmd[redis_cmd.index("--appendfsync") + 1] == "always",
      "redis: fsync on every write")
redis_dir = redis_cmd[redis_cmd.index("--dir") + 1]
vols = services["redis"].get("volumes", [])
check(any(str(v).split(":")[1] == redis_dir for v in vols if ":" in str(v)), f"redis: {redis_dir} is a volume")
named = [str(v).split(":")[0] for v in vols if ":" in str(v)]
check(all(n in (compose.get("volumes") or {}) for n in named if not n.startswith((".", "/"))),
      "redis: its named volume is declared")

for name in ("redis", "api", "worker"):
    check("healthcheck" in services[name] and services[name]["healthcheck"].get("test"), f"{name}: health check")
for name in ("api", "worker"):
    dep = services[name].get("depends_on", {})
    cond = dep.get("redis", {}).get("condition") if isinstance(dep, dict) else None
    check(cond == "service_healthy", f"{name}: starts after redis is healthy")
api_port = [str(x) for x in services["api"]["command"]]
port = api_port[api_port.index("--port") + 1]
check(any(str(p).endswith(":" + port) for p in services["api"].get("ports", [])), f"api: container port {port} published")
check("ports" not in services["worker"], "worker: no published port (it serves no HTTP)")
print(f"{len(failures)} failures")
sys.exit(1 if failures else 0)
