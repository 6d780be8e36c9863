#!/usr/bin/env python3
"""The stdlib Python client against a real lucentd: example script end to end, errors with pointers.

Usage: python_client_test.py LUCENTD CLIENT_DIR
"""
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request

lucentd, client_dir = sys.argv[1], sys.argv[2]
sys.path.insert(0, client_dir)
from lucent_client import Client, LucentError  # noqa: E402

SCENE = {
    "film": {"width": 24, "height": 16},
    "camera": {"type": "perspective", "position": [0, 1, 4], "look_at": [0, 1, 0], "up": [0, 1, 0], "fov_y": 40},
    "render": {"mode": "path", "spp": 32, "max_depth": 3, "seed": 0},
    "materials": {"white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]}},
    "shapes": [{"type": "sphere", "center": [0, 1, 0], "radius": 1, "material": "white"}],
    "lights": [{"type": "point", "position": [0, 5, 2], "intensity": [50, 50, 50]}],
}

with tempfile.TemporaryDirectory() as tmp:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([lucentd, "--port", str(port), "--data", tmp, "--assets", tmp],
                            stderr=subprocess.DEVNULL)
    try:
        url = f"http://127.0.0.1:{port}"
        for _ in range(100):
            try:
                urllib.request.urlopen(url + "/healthz", timeout=1)
                break
            except OSError:
                time.sleep(0.05)
        scene_path = os.path.join(tmp, "scene.json")
        out = os.path.join(tmp, "out.png")
        with open(scene_path, "w") as f:
            json.dump(SCENE, f)
        example = os.path.join(client_dir, "example.py")
        r = subprocess.run([sys.executable, example, scene_path, out, "--server", url], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        with open(out, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
        c = Client(url)
        job = r.stdout.strip()
        assert c.status(job)["state"] == "done"
        assert c.convergence(job), "convergence series is empty"
        assert c.jobs()[0]["id"] == job
        bad = dict(SCENE, shapes=[dict(SCENE["shapes"][0], material="nope")])
        try:
            c.submit(bad)
            raise AssertionError("invalid scene accepted")
        except LucentError as e:
            assert e.status == 422 and e.pointer == "/shapes/0/material", e
        print("python client ok")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
