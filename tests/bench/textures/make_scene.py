#!/usr/bin/env python3
"""N textured quads, one 4096x4096 grey PNG each (tests/bench/textures/run.sh; issue 27).

make_scene.py DIR N [SIZE]: writes DIR/grey<i>.png (8-bit RGB, equal channels: a vertical gradient, ~60 KB
each, made with oiiotool) and DIR/scene.json, a 256x64 1-spp path scene whose set-up is the textures'.
"""
import json
import os
import subprocess
import sys

out, n = sys.argv[1], int(sys.argv[2])
size = int(sys.argv[3]) if len(sys.argv) > 3 else 4096
os.makedirs(out, exist_ok=True)
materials, shapes = {}, []
for i in range(n):
    png = os.path.join(out, f"grey{i}.png")
    if not os.path.exists(png):
        top, bottom = 0.1 + 0.8 * (i % 8) / 8, 0.9 - 0.7 * (i % 8) / 8
        subprocess.run(["oiiotool", "--pattern", f"fill:top={top}:bottom={bottom}", f"{size}x{size}", "3",
                        "-d", "uint8", "-o", png], check=True)
    materials[f"m{i}"] = {"type": "diffuse", "albedo": {"file": f"grey{i}.png", "filter": "trilinear"}}
    x = -0.5 * n + i + 0.5
    shapes.append({"type": "mesh", "material": f"m{i}",
                   "positions": [x - 0.45, -0.45, 0, x + 0.45, -0.45, 0, x + 0.45, 0.45, 0, x - 0.45, 0.45, 0],
                   "uvs": [0, 1, 1, 1, 1, 0, 0, 0], "indices": [0, 1, 2, 0, 2, 3]})
scene = {"film": {"width": 256, "height": 64},
         "camera": {"type": "perspective", "position": [0, 0, 6 * max(1, n / 8)], "look_at": [0, 0, 0], "up": [0, 1, 0],
                    "fov_y": 20},
         "render": {"mode": "path", "spp": 1, "max_depth": 2}, "materials": materials, "shapes": shapes,
         "lights": [{"type": "point", "position": [0, 2, 6], "intensity": [40, 40, 40]}]}
with open(os.path.join(out, "scene.json"), "w") as f:
    json.dump(scene, f)
