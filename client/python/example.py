#!/usr/bin/env python3
"""Submit a scene to lucentd (uploading the files it references that the server lacks), stream its
progress, save the final image.

    python3 client/python/example.py SCENE.json OUT.png [--server URL] [--token-file FILE] [--no-upload]

--no-upload sends the scene alone: its `file` values then resolve in the server's --assets folder.
"""
import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lucent_client import AssetError, Client, LucentError  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("scene")
    ap.add_argument("output")
    ap.add_argument("--server", default="http://127.0.0.1:8080")
    ap.add_argument("--token-file")
    ap.add_argument("--no-upload", action="store_true")
    a = ap.parse_args()
    token = open(a.token_file).read().strip() if a.token_file else None
    client = Client(a.server, token=token)
    try:
        job = client.submit(Path(a.scene).read_bytes() if a.no_upload else Path(a.scene))
    except AssetError as e:
        print(f"error: {e.pointer}: {e.message}", file=sys.stderr)
        return 2
    except LucentError as e:
        print(f"error: {e.pointer or ''}: {e.message}", file=sys.stderr)
        return 2
    print(job)
    images = 0
    final = None
    for event, data in client.events(job):
        if event == "progress":
            p = data.get("progress", {})
            print(f"\r{p.get('spp', 0)}/{p.get('target_spp', 0)} spp  error {data.get('error_estimate')}",
                  end="", file=sys.stderr)
        elif event == "image":
            images += 1
        else:
            final = (event, data)
    print(file=sys.stderr)
    event, data = final
    if event != "done":
        print(f"job {event}: {data.get('error', '')}", file=sys.stderr)
        return 1
    client.save_image(job, a.output)
    print(f"{event}: {len(client.convergence(job))} passes, {images} partial images, wrote {a.output}",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
