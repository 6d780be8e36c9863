"""Scene folders for the client tests, made from the checked-in Blender exports: a .gltf with its .bin
and a PNG in a subfolder, an OBJ with its MTL and texture, and a small PNG decoder (stdlib zlib) to look
at the results."""
import json
import struct
import zlib
from pathlib import Path


def read_glb(path):
    data = Path(path).read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2
    chunks, at = [], 12
    while at < length:
        n, kind = struct.unpack_from("<II", data, at)
        chunks.append((kind, data[at + 8:at + 8 + n]))
        at += 8 + n
    doc = json.loads(chunks[0][1])
    binary = chunks[1][1] if len(chunks) > 1 else b""
    return doc, binary


def split_glb(glb, folder, name="model.gltf", bin_name="model.bin", image_dir="textures"):
    """Writes `glb` as folder/name + folder/bin_name + folder/image_dir/<image>.png: the files a glTF
    user has. Returns the image paths (relative to folder)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    doc, binary = read_glb(glb)
    (folder / bin_name).write_bytes(binary)
    doc["buffers"] = [{"byteLength": len(binary), "uri": bin_name}]
    images = []
    for i, img in enumerate(doc.get("images", [])):
        view = doc["bufferViews"][img.pop("bufferView")]
        img.pop("mimeType", None)
        rel = f"{image_dir}/image {i}.png"  # a space: the URI is percent-encoded
        (folder / image_dir).mkdir(exist_ok=True)
        off = view.get("byteOffset", 0)
        (folder / rel).write_bytes(binary[off:off + view["byteLength"]])
        img["uri"] = rel.replace(" ", "%20")
        images.append(rel)
    (folder / name).write_text(json.dumps(doc, indent=1))
    return images


def quad_scene(shape):
    """The textured quad (XZ plane, facing +Y, 2 x 2) seen from above, filling a 32 x 32 film."""
    return {
        "film": {"width": 32, "height": 32},
        "camera": {"type": "orthographic", "position": [0, 3, 0], "look_at": [0, 0, 0], "up": [0, 0, -1],
                   "height": 2},
        "render": {"mode": "path", "spp": 4, "max_depth": 1, "seed": 3},
        "materials": {"grey": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
        "shapes": [shape],
        "lights": [{"type": "environment", "radiance": [1, 1, 1]}],
    }


def obj_folder(folder, texture_png):
    """A 2 x 2 quad OBJ (XZ plane, facing +Y) with an MTL whose map_Kd (with options) is texture_png."""
    folder = Path(folder)
    (folder / "tex").mkdir(parents=True, exist_ok=True)
    (folder / "tex" / "wood.png").write_bytes(Path(texture_png).read_bytes())
    (folder / "quad.mtl").write_text("newmtl quad\nKd 1 1 1\nmap_Kd -s 1 1 1 -o 0 0 tex/wood.png\n"
                                     "map_Ka tex/ignored-ambient.png\n")
    (folder / "quad.obj").write_text("mtllib quad.mtl\n"
                                     "v -1 0 1\nv 1 0 1\nv 1 0 -1\nv -1 0 -1\n"
                                     "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 1 0\n"
                                     "usemtl quad\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    return folder


def png_pixels(data):
    """(width, height, rows of RGB tuples) of an 8-bit RGB or RGBA PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    at, idat, width = 8, b"", 0
    while at < len(data):
        n, kind = struct.unpack_from(">I4s", data, at)
        body = data[at + 8:at + 8 + n]
        if kind == b"IHDR":
            width, height, depth, colour = struct.unpack_from(">IIBB", body)
            assert depth == 8 and colour in (2, 6), (depth, colour)
            channels = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        at += 12 + n
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - channels] if x >= channels else 0
            b, c = prev[x], prev[x - channels] if x >= channels else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append([tuple(line[i:i + 3]) for i in range(0, stride, channels)])
        prev = line
    return width, height, rows
