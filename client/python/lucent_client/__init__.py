"""Client for lucentd, the Lucent render server (docs/api.md). Standard library only.

    from pathlib import Path
    from lucent_client import Client

    c = Client("http://127.0.0.1:8080")           # or the LUCENT_SERVER environment variable
    job = c.submit(Path("car/scene.json"))         # uploads the files the server lacks, then queues
    for event, data in c.events(job):              # server-sent events until done/failed/cancelled
        print(event, data.get("progress"))
    c.save_image(job, "car.exr")                   # linear float; .png for 8-bit sRGB

    job = c.submit_glb("model.glb", width=640, height=480, spp=64)
"""
from .assets import find_assets, sha256_file
from .client import DEFAULT_SERVER, FINAL_EVENTS, Client, Event, Upload
from .errors import AssetError, LucentError, ServerUnreachable

__version__ = "1.0.0"
__all__ = ["Client", "Event", "Upload", "LucentError", "ServerUnreachable", "AssetError", "find_assets",
           "sha256_file", "FINAL_EVENTS", "DEFAULT_SERVER", "__version__"]
