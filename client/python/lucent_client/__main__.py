"""``lucent-py`` / ``python3 -m lucent_client``: submit a scene (with its files) or a GLB, follow it, save
the image.

    lucent-py SCENE.json|MODEL.glb [-o OUT.png|OUT.exr] [--server URL] [--token-file FILE] [--priority N]
              [--width W --height H --spp N --seconds S --mode M  (GLB only)]

Exit codes as the ``lucent`` CLI's: 0 done, 2 invalid input (``error: <pointer>: <message>``), 1 anything
else.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from .client import Client
from .errors import AssetError, LucentError


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="lucent-py", description="Submit a scene or a GLB to lucentd and follow it.")
    ap.add_argument("scene", type=Path)
    ap.add_argument("-o", "--output", type=Path)
    ap.add_argument("--server", help="default: $LUCENT_SERVER, else http://127.0.0.1:8080")
    ap.add_argument("--token-file", type=Path)
    ap.add_argument("--priority", type=int)
    for name, kind in (("width", int), ("height", int), ("spp", int), ("seconds", float), ("mode", str)):
        ap.add_argument("--" + name, type=kind, help="GLB only")
    a = ap.parse_args(argv)
    token = a.token_file.read_text().strip() if a.token_file else None
    client = Client(a.server, token=token)

    def bar(done: int, total: int) -> None:
        if sys.stderr.isatty() and total >= 1 << 20:
            print(f"\rupload {done / 2**20:.1f} / {total / 2**20:.1f} MiB", end="", file=sys.stderr)

    try:
        if a.scene.suffix.lower() == ".glb":
            job = client.submit_glb(a.scene, width=a.width, height=a.height, spp=a.spp, seconds=a.seconds,
                                    mode=a.mode, priority=a.priority, progress=bar)
        else:
            job = client.submit(a.scene, priority=a.priority, progress=bar)
    except AssetError as e:
        print(f"error: {e.pointer}: {e.message}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except LucentError as e:
        print(f"error: {e.pointer or ''}: {e.message}" if e.pointer else f"error: {e.message}", file=sys.stderr)
        for name in e.missing:
            print(f"  missing: {name}", file=sys.stderr)
        return 2 if e.status in (400, 413, 422, 424) else 1
    print(job)
    final = None
    for event, data in client.events(job):
        if event == "progress":
            p = data.get("progress", {})
            if sys.stderr.isatty():
                print(f"\r{p.get('spp', 0)}/{p.get('target_spp', 0)} spp", end="", file=sys.stderr)
        elif event != "image":
            final = (event, data)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    assert final is not None
    if final[0] != "done":
        print(f"job {final[0]}: {final[1].get('error', '')}", file=sys.stderr)
        return 1
    if a.output:
        client.save_image(job, a.output)
        print(f"wrote {a.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
