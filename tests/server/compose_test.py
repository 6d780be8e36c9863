#!/usr/bin/env python3
"""deploy/compose.yaml and deploy/run.sh describe the same lucentd service (no Docker engine here).

Stdlib only: a small parser for the block-style YAML subset compose.yaml uses (maps, "- " lists, JSON-style
flow lists). Usage: compose_test.py DEPLOY_DIR
"""
import json
import re
import sys
from pathlib import Path


def parse_yaml(text):
    lines = []
    for raw in text.splitlines():
        stripped = raw.split(" #")[0].rstrip() if not raw.lstrip().startswith("#") else ""
        if stripped.strip():
            lines.append((len(stripped) - len(stripped.lstrip()), stripped.strip()))
    pos = 0

    def scalar(v):
        v = v.strip()
        if v.startswith("[") or v.startswith("{"):
            return json.loads(v)
        if len(v) >= 2 and v[0] == v[-1] and v[0] in "\"'":
            return v[1:-1]
        return v

    def block(indent):
        nonlocal pos
        if pos < len(lines) and lines[pos][1].startswith("- "):
            out = []
            while pos < len(lines) and lines[pos][0] == indent and lines[pos][1].startswith("- "):
                out.append(scalar(lines[pos][1][2:]))
                pos += 1
            return out
        out = {}
        while pos < len(lines) and lines[pos][0] == indent:
            key, _, rest = lines[pos][1].partition(":")
            pos += 1
            if rest.strip():
                out[key.strip()] = scalar(rest)
            elif pos < len(lines) and lines[pos][0] > indent:
                out[key.strip()] = block(lines[pos][0])
            else:
                out[key.strip()] = None
        return out

    doc = block(0)
    assert pos == len(lines), f"unparsed line: {lines[pos]}"
    return doc


def flags(argv):
    out, i = {}, 0
    while i < len(argv):
        assert argv[i].startswith("--"), f"not a flag: {argv[i]}"
        out[argv[i]] = argv[i + 1]
        i += 2
    return out


def main():
    deploy = Path(sys.argv[1])
    compose = parse_yaml((deploy / "compose.yaml").read_text())
    run_sh = (deploy / "run.sh").read_text()
    dockerfile = (deploy / "Dockerfile").read_text()
    failures = []

    def check(cond, what):
        if not cond:
            failures.append(what)

    svc = compose.get("services", {}).get("lucentd")
    check(svc is not None, "services.lucentd exists")
    svc = svc or {}
    build = svc.get("build", {})
    check((deploy.parent / build.get("context", "?").replace("..", ".")).exists() or build.get("context") == "..",
          "build.context is the repository root")
    check(build.get("dockerfile") == "deploy/Dockerfile" and (deploy / "Dockerfile").exists(), "build.dockerfile")

    cmd = svc.get("command", [])
    check(isinstance(cmd, list) and cmd, "command is a list")
    f = flags(cmd)
    defaults = dict(re.findall(r"^DEFAULT_(\w+)=(\S+)$", run_sh, re.M))
    for name in ("HOST", "PORT", "DATA", "ASSETS"):
        check(f"--{name.lower()}" in f, f"compose command sets --{name.lower()} like run.sh")
    check(f.get("--port") == defaults.get("PORT"), f"port {f.get('--port')} == run.sh default {defaults.get('PORT')}")
    check(defaults.get("HOST") == "127.0.0.1", "run.sh binds loopback by default")
    # In the container lucentd listens on its own interface; the host side is loopback like run.sh.
    ports = svc.get("ports", [])
    check(f"{defaults.get('HOST')}:{defaults.get('PORT')}:{f.get('--port')}" in ports,
          f"ports publish {defaults.get('HOST')}:{defaults.get('PORT')} -> container {f.get('--port')}: {ports}")
    check("exec ./build/bin/lucentd" in run_sh, "run.sh execs build/bin/lucentd")

    vols = svc.get("volumes", [])
    data_mounts = [v for v in vols if v.split(":")[1] == f.get("--data")]
    check(len(data_mounts) == 1, f"a volume is mounted at --data {f.get('--data')}: {vols}")
    if data_mounts:
        check(data_mounts[0].split(":")[0] in (compose.get("volumes") or {}), "the data volume is declared")

    hc = svc.get("healthcheck", {})
    test = hc.get("test", [])
    check(any("/healthz" in str(t) for t in test), "healthcheck probes /healthz")
    check(any(f":{f.get('--port')}/healthz" in str(t) for t in test), "healthcheck uses the service port")

    m = re.search(r"^CMD (\[.*\])$", dockerfile, re.M)
    check(m is not None and json.loads(m.group(1)) == cmd, "Dockerfile CMD == compose command")
    check("FROM debian:bookworm AS build" in dockerfile and "FROM debian:bookworm-slim" in dockerfile,
          "multi-stage bookworm build + slim runtime")
    check("LUCENT_DEPS=minimal bash deploy/deps.sh" in dockerfile, "build stage installs deps via deps.sh")

    if failures:
        for x in failures:
            print("FAIL:", x)
        return 1
    print("compose.yaml, Dockerfile and run.sh agree")
    return 0


if __name__ == "__main__":
    sys.exit(main())
