#!/usr/bin/env python3
"""Writes the glTF test assets of tests/geometry (checked in; rerun only to change them).

quad.gltf + quad.bin + quad_basecolor.png: a textured unit quad under a two-level node hierarchy
(parent: TRS, child: matrix) in scene 1, the default scene; scene 0 holds another node that must not be
imported; a LINES primitive that must be skipped. quad.glb: the same content as one binary file.
"""
import json
import math
import struct
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

positions = [(-0.5, -0.5, 0.0), (0.5, -0.5, 0.0), (0.5, 0.5, 0.0), (-0.5, 0.5, 0.0)]
normals = [(0.0, 0.0, 1.0)] * 4
uvs = [(0.0, 1.0), (1.0, 1.0), (1.0, 0.0), (0.0, 0.0)]  # glTF: v = 0 is the image's top row
indices = [0, 1, 2, 0, 2, 3]
line_indices = [0, 1]

def pack(fmt, rows):
    return b"".join(struct.pack("<" + fmt, *r) for r in rows)

chunks = [
    pack("3f", positions),
    pack("3f", normals),
    pack("2f", uvs),
    struct.pack("<6H", *indices) + b"\0\0",  # padded to 4 bytes
    struct.pack("<2B", *line_indices) + b"\0\0",
]
views, offset = [], 0
for c in chunks:
    views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(c)})
    offset += len(c)
binary = b"".join(chunks)
views[3]["byteLength"] = 12
views[4]["byteLength"] = 2

s45 = math.sin(math.pi / 4)
doc = {
    "asset": {"version": "2.0", "generator": "lucent tests/data/gltf/make_quad_gltf.py"},
    "scene": 1,
    "scenes": [{"name": "unused", "nodes": [2]}, {"name": "main", "nodes": [0]}],
    "nodes": [
        # parent: T * R * S with R = 90 degrees about +z, S = 2
        {"name": "parent", "translation": [1, 2, 3], "rotation": [0, 0, s45, s45], "scale": [2, 2, 2],
         "children": [1]},
        # child: a column-major matrix translating by (0, 0, -1)
        {"name": "quad", "mesh": 0, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -1, 1]},
        {"name": "not-in-default-scene", "mesh": 0},
    ],
    "meshes": [{"name": "quad", "primitives": [
        {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0, "mode": 4},
        {"attributes": {"POSITION": 0}, "indices": 4, "mode": 1},
    ]}],
    "materials": [{
        "name": "checker",
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0], "baseColorTexture": {"index": 0},
                                 "metallicFactor": 0.25, "roughnessFactor": 0.5},
        "emissiveFactor": [0.1, 0.2, 0.3],
    }],
    "textures": [{"source": 0}],
    "images": [{"uri": "quad_basecolor.png"}],
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
         "min": [-0.5, -0.5, 0.0], "max": [0.5, 0.5, 0.0]},
        {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
        {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"},
        {"bufferView": 4, "componentType": 5121, "count": 2, "type": "SCALAR"},
    ],
    "bufferViews": views,
}

def write_png(path, w, h, pixel):
    raw = b"".join(b"\0" + b"".join(bytes(pixel(x, y)) for x in range(w)) for y in range(h))
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    path.write_bytes(png)

# .gltf + external .bin
text_doc = dict(doc, buffers=[{"uri": "quad.bin", "byteLength": len(binary)}])
(HERE / "quad.gltf").write_text(json.dumps(text_doc, indent=1) + "\n")
(HERE / "quad.bin").write_bytes(binary)
write_png(HERE / "quad_basecolor.png", 4, 4,
          lambda x, y: (230, 230, 230) if (x // 2 + y // 2) % 2 == 0 else (40, 40, 40))

# .glb: JSON chunk + BIN chunk, each padded to 4 bytes (JSON with spaces, BIN with zeros)
glb_doc = dict(doc, buffers=[{"byteLength": len(binary)}])
js = json.dumps(glb_doc).encode()
js += b" " * (-len(js) % 4)
bn = binary + b"\0" * (-len(binary) % 4)
body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(bn), 0x004E4942) + bn
(HERE / "quad.glb").write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
