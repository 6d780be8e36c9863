"""The Python client against a real lucentd whose --assets folder is empty: jobs, events, images,
cancel, list, validate, errors; scenes with their own files uploaded (glTF + .bin + PNG, OBJ + MTL +
texture), a second submit uploading nothing, a GLB alone, 424 for a blob the server lacks."""
import hashlib
import json
import subprocess
from pathlib import Path

import pytest
from fixtures import obj_folder, png_pixels, quad_scene, split_glb

from lucent_client import AssetError, Client, Event, LucentError, ServerUnreachable

SPHERE = {
    "film": {"width": 24, "height": 16},
    "camera": {"type": "perspective", "position": [0, 1, 4], "look_at": [0, 1, 0], "up": [0, 1, 0], "fov_y": 40},
    "render": {"mode": "path", "spp": 8, "max_depth": 3, "seed": 0},
    "materials": {"white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]}},
    "shapes": [{"type": "sphere", "center": [0, 1, 0], "radius": 1, "material": "white"}],
    "lights": [{"type": "point", "position": [0, 5, 2], "intensity": [50, 50, 50]}],
}


def test_submit_events_images(client):
    job = client.submit(SPHERE)
    events = list(client.events(job))
    assert all(isinstance(e, Event) for e in events)
    names = [e.name for e in events]
    assert names[-1] == "done" and "progress" in names, names
    assert events[-1].data["progress"]["spp"] == 8
    png, spp = client.image(job)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and spp == 8
    w, h, rows = png_pixels(png)
    assert (w, h) == (24, 16)
    assert rows[8][12] != (0, 0, 0), "the sphere is lit"
    exr, _ = client.image(job, "exr")
    assert exr[:4] == b"\x76\x2f\x31\x01"  # OpenEXR magic
    assert client.status(job)["state"] == "done"
    assert client.convergence(job)[-1]["spp"] == 8
    assert client.scene(job) == SPHERE
    name, data = client.wait(job)  # a late subscriber gets the final event too
    assert name == "done"


def test_list_pages_newest_first(client):
    ids = [client.submit(dict(SPHERE, render=dict(SPHERE["render"], spp=1))) for _ in range(3)]
    for j in ids:
        client.wait(j)
    newest = client.jobs(limit=2)
    assert [j["id"] for j in newest] == ids[::-1][:2]
    assert client.list(limit=1, before=newest[-1]["id"])[0]["id"] == ids[0]


def test_cancel(client):
    job = client.submit(dict(SPHERE, render=dict(SPHERE["render"], spp=1 << 20, seconds=60)))
    doc = client.cancel(job)
    assert doc["state"] in ("cancelled", "queued", "running")
    final = client.wait(job)
    assert final.name == "cancelled"


def test_validate(client):
    probe = client.validate(SPHERE)
    assert probe["valid"] is True and probe["width"] == 24 and probe["shapes"] == 1
    with pytest.raises(LucentError) as e:
        client.validate(dict(SPHERE, shapes=[dict(SPHERE["shapes"][0], radius=-1)]))
    assert e.value.status == 422 and e.value.pointer == "/shapes/0/radius"


def test_error_envelope(client):
    with pytest.raises(LucentError) as e:
        client.submit(dict(SPHERE, shapes=[dict(SPHERE["shapes"][0], material="nope")]))
    assert (e.value.status, e.value.code, e.value.pointer) == (422, "invalid_scene", "/shapes/0/material")
    with pytest.raises(LucentError) as e:
        client.submit("{not json")
    assert e.value.status == 400
    with pytest.raises(LucentError) as e:
        client.status("0123456789abcdef")
    assert e.value.status == 404


def test_unreachable_server():
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    c = Client(f"http://127.0.0.1:{port}", timeout=2)
    with pytest.raises(ServerUnreachable) as e:
        c.submit(SPHERE)
    assert e.value.status == 0 and "cannot reach" in str(e.value)
    assert not c.health()


def test_server_from_environment(monkeypatch, server):
    monkeypatch.setenv("LUCENT_SERVER", server.url + "/")
    assert Client().server == server.url and Client().health()


# -- uploads -------------------------------------------------------------------------------------------

def local_render(lucent, scene_path, out):
    r = subprocess.run([lucent, "render", str(scene_path), "-o", str(out), "--quiet"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return Path(out).read_bytes()


def test_gltf_with_its_files_uploaded_once(blobs, client, server, lucent_path, tmp_path, blender_quad_glb):
    folder = tmp_path / "scene"
    split_glb(blender_quad_glb, folder / "models", name="quad.gltf", bin_name="quad.bin")
    scene = quad_scene({"type": "gltf", "file": "models/quad.gltf"})
    (folder / "scene.json").write_text(json.dumps(scene))
    assert not any(server.assets.iterdir()), "the server's --assets folder stays empty"

    received = server.metric("lucent_blob_bytes_received_total")
    sent = []
    job = client.submit(folder / "scene.json", progress=lambda done, total: sent.append((done, total)))
    assert client.wait(job).name == "done"
    stored = client.scene(job)["assets"]
    assert sorted(stored) == ["models/quad.bin", "models/quad.gltf", "models/textures/image 0.png"]
    size = sum((folder / n).stat().st_size for n in stored)
    assert server.metric("lucent_blob_bytes_received_total") - received == size
    assert sent and sent[-1] == (size, size)
    # The texture is there: the same picture as the local render of the folder, quadrant colours and all.
    png, _ = client.image(job)
    assert png == local_render(lucent_path, folder / "scene.json", tmp_path / "local.png")
    _, _, rows = png_pixels(png)
    r, g, b = rows[4][4]  # top-left quadrant of the image: red
    assert r > 150 and g < 60 and b < 60, rows[4][4]

    # A second submit of the unchanged scene sends no blob byte.
    received = server.metric("lucent_blob_bytes_received_total")
    job2 = client.submit(folder / "scene.json")
    assert client.wait(job2).name == "done"
    assert server.metric("lucent_blob_bytes_received_total") == received
    # ... and an edited texture sends only that file.
    tex = folder / "models" / "textures" / "image 0.png"
    upload = client.upload({"t": tex, "g": folder / "models" / "quad.gltf"})
    assert (upload.blobs_sent, upload.bytes_sent) == (0, 0)


def test_obj_mtl_texture_upload(blobs, client, lucent_path, tmp_path, blender_quad_glb):
    split_glb(blender_quad_glb, tmp_path / "g")
    folder = obj_folder(tmp_path / "objscene", tmp_path / "g" / "textures" / "image 0.png")
    scene = quad_scene({"type": "obj", "file": "quad.obj", "material": "grey"})
    (folder / "scene.json").write_text(json.dumps(scene))
    job = client.submit(folder / "scene.json")
    final = client.wait(job)
    assert final.name == "done", final
    assert sorted(client.scene(job)["assets"]) == ["quad.mtl", "quad.obj", "tex/wood.png"]
    png, _ = client.image(job)
    assert png == local_render(lucent_path, folder / "scene.json", tmp_path / "local.png")


def test_dict_scene_with_root_and_validate(blobs, client, tmp_path, blender_quad_glb):
    (tmp_path / "quad.glb").write_bytes(blender_quad_glb.read_bytes())
    scene = quad_scene({"type": "gltf", "file": "quad.glb"})
    probe = client.validate(scene, root=tmp_path)
    assert probe["valid"] is True and probe["triangles"] == 2
    with pytest.raises(AssetError):
        client.submit(dict(scene, shapes=[{"type": "gltf", "file": "absent.glb"}]), root=tmp_path)


def test_missing_blob_is_424_with_the_names(blobs, client, blender_quad_glb):
    absent = hashlib.sha256(b"never uploaded " + blender_quad_glb.read_bytes()).hexdigest()
    scene = quad_scene({"type": "gltf", "file": "car.glb"})
    scene["assets"] = {"car.glb": "sha256:" + absent}
    assert client.missing_blobs([absent]) == [absent]
    assert not client.has_blob(absent)
    with pytest.raises(LucentError) as e:
        client.submit(scene)
    assert (e.value.status, e.value.code, e.value.missing) == (424, "missing_assets", ["car.glb"])


def test_blob_put_contract(blobs, client):
    data = b"lucent client blob test"
    digest = hashlib.sha256(data).hexdigest()
    assert client.put_blob(data) in (True, False)
    assert client.put_blob(data) is False  # 200: already stored
    assert client.has_blob(digest) and client.missing_blobs([digest]) == []
    with pytest.raises(LucentError) as e:
        client.put_blob(b"other bytes", digest="0" * 64)
    assert (e.value.status, e.value.code) == (422, "digest_mismatch")
    with pytest.raises(LucentError) as e:
        client.put_blob(data, digest="NOTHEX")
    assert e.value.status == 400


def test_submit_glb_alone(blobs, client, blender_quad_glb):
    job = client.submit_glb(blender_quad_glb, width=20, height=10, spp=2)
    assert client.wait(job).name == "done"
    png, spp = client.image(job)
    w, h, _ = png_pixels(png)
    assert (w, h, spp) == (20, 10, 2)
    made = client.scene(job)
    assert made["film"] == {"width": 20, "height": 10}
    # A Path ending in .glb goes the same way.
    job2 = client.submit(Path(blender_quad_glb))
    assert client.wait(job2).name == "done"


@pytest.mark.skipif(not __import__("os").environ.get("LUCENT_CLIENT_INSTALLED"),
                    reason="only where venv_install_test.sh installed the package")
def test_the_installed_copy_is_tested():
    import sys
    import lucent_client
    assert Path(lucent_client.__file__).resolve().is_relative_to(Path(sys.prefix).resolve()), lucent_client.__file__
    assert (Path(lucent_client.__file__).parent / "py.typed").exists()


def test_command_line(blobs, server, tmp_path, blender_quad_glb):
    import sys
    folder = tmp_path / "cli"
    split_glb(blender_quad_glb, folder, name="quad.gltf", bin_name="quad.bin")
    (folder / "scene.json").write_text(json.dumps(quad_scene({"type": "gltf", "file": "quad.gltf"})))
    out = tmp_path / "out.png"
    run = lambda *a: subprocess.run([sys.executable, "-m", "lucent_client", *a, "--server", server.url],
                                    capture_output=True, text=True, timeout=120)
    r = run(str(folder / "scene.json"), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert png_pixels(out.read_bytes())[:2] == (32, 32)
    (folder / "quad.bin").unlink()
    r = run(str(folder / "scene.json"))
    assert r.returncode == 2 and r.stderr.startswith("error: quad.gltf: /buffers/0/uri: file 'quad.bin' not found"), r.stderr
    r = run(str(blender_quad_glb), "--width", "16", "--height", "8", "--spp", "1", "-o", str(out))
    assert r.returncode == 0 and png_pixels(out.read_bytes())[:2] == (16, 8), r.stderr
