#!/usr/bin/env python3
"""scenes/cornell.json at WIDTH x HEIGHT and SPP samples, with no time budget, on stdout (for the
benchmark scripts): tests/bench/cornell_scene.py WIDTH HEIGHT SPP"""
import json
import os
import sys

w, h, spp = (int(a) for a in sys.argv[1:4])
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scenes", "cornell.json")) as f:
    s = json.load(f)
s["film"] = {"width": w, "height": h}
s["render"]["spp"] = spp
s["render"].pop("seconds", None)
json.dump(s, sys.stdout)
