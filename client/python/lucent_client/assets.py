"""The files a scene references, with their dependencies, named as the server's asset manifest names them.

A scene's ``"assets": {"models/car.gltf": "sha256:<hex>", ...}`` maps relative names to blobs
(docs/api.md, *Assets*). The names are the scene's own ``file`` values and, for each file, what it
references in turn, relative to that file's folder:

- ``.obj``: its ``mtllib`` libraries, and the textures those name (``map_Kd``, ``map_Ks``, ``map_Ke``,
  ``norm``, ``map_Bump``/``bump``, ``map_d``: the statements Lucent reads), relative to the OBJ's folder;
- ``.gltf`` / ``.glb``: ``buffers[].uri`` and ``images[].uri`` (percent-decoded; ``data:`` URIs are
  inside the file and need nothing).

Everything else (PNG, JPEG, EXR, ...) is a leaf.
"""
from __future__ import annotations

import hashlib
import json
import os
import posixpath
import re
import struct
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Optional, Tuple, Union
from urllib.parse import unquote

from .errors import AssetError

__all__ = ["find_assets", "sha256_file", "scene_file_fields", "check_name", "MAX_NAME_BYTES"]

PathLike = Union[str, "os.PathLike[str]"]

MAX_NAME_BYTES = 1024
# The MTL statements whose texture Lucent's OBJ importer reads (docs/scene-format.md, OBJ table).
_MTL_TEXTURES = {"map_kd", "map_ks", "map_ke", "norm", "map_bump", "bump", "map_d"}
# Texture options of an MTL map statement and how many values follow each (-o/-s/-t take 1 to 3 numbers).
_MTL_OPTION_ARGS = {"-blendu": 1, "-blendv": 1, "-clamp": 1, "-boost": 1, "-bm": 1, "-imfchan": 1,
                    "-type": 1, "-colorspace": 1, "-texres": 1, "-cc": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3}
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def sha256_file(path: PathLike, chunk: int = 1 << 20) -> str:
    """The lowercase hex SHA-256 of a file, read in pieces (never whole in memory)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            block = f.read(chunk)
            if not block:
                return h.hexdigest()
            h.update(block)


def _escape(token: str) -> str:
    return token.replace("~", "~0").replace("/", "~1")


def scene_file_fields(scene: Any, pointer: str = "") -> Iterator[Tuple[str, str]]:
    """Yields (JSON pointer, value) of every string ``file`` field of a scene document, the top-level
    ``assets`` map aside."""
    if isinstance(scene, dict):
        for key, value in scene.items():
            if pointer == "" and key == "assets":
                continue
            here = pointer + "/" + _escape(str(key))
            if key == "file" and isinstance(value, str):
                yield here, value
            else:
                yield from scene_file_fields(value, here)
    elif isinstance(scene, list):
        for i, value in enumerate(scene):
            yield from scene_file_fields(value, f"{pointer}/{i}")


def check_name(name: str, where: str) -> str:
    """A manifest name as the server accepts it: relative, normalized, '/'-separated, no '..'; the
    normalized name is returned, an :class:`AssetError` raised otherwise."""
    if not name:
        raise AssetError(where, "empty file name")
    if "\0" in name:
        raise AssetError(where, f"file name {name!r} contains a NUL byte")
    if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name):
        raise AssetError(where, f"'{name}' is an absolute path; give a path relative to the scene's folder")
    norm = posixpath.normpath(name)
    if norm == ".." or norm.startswith("../"):
        raise AssetError(where, f"'{name}' is outside the scene's folder")
    if norm == ".":
        raise AssetError(where, f"'{name}' names a folder, not a file")
    if len(norm.encode("utf-8")) > MAX_NAME_BYTES:
        raise AssetError(where, f"file name longer than {MAX_NAME_BYTES} bytes")
    return norm


class _Finder:
    def __init__(self, root: Path) -> None:
        self.root = root.resolve()
        self.files: Dict[str, Path] = {}

    def add(self, name: str, where: str, optional_backslash: bool = False) -> None:
        name = check_name(name, where)
        path = self.root / name
        if optional_backslash and "\\" in name and not path.is_file():
            # Windows-made MTL files: the importer tries the name as written, then with '/' separators.
            name = check_name(name.replace("\\", "/"), where)
            path = self.root / name
        if name in self.files:
            return
        try:
            inside = path.resolve().is_relative_to(self.root) if hasattr(Path, "is_relative_to") else \
                str(path.resolve()).startswith(str(self.root) + os.sep)
        except OSError as e:
            raise AssetError(where, f"cannot resolve '{name}': {e}") from None
        if not inside:
            raise AssetError(where, f"'{name}' leads outside {self.root} (a symbolic link?)")
        if not path.is_file():
            raise AssetError(where, f"file '{name}' not found in {self.root}")
        self.files[name] = path
        suffix = path.suffix.lower()
        if suffix == ".obj":
            self._obj(name, path)
        elif suffix == ".gltf":
            self._gltf(name, path, self._read_json(name, path))
        elif suffix == ".glb":
            self._gltf(name, path, self._glb_json(name, path))

    @staticmethod
    def _beside(name: str, ref: str) -> str:
        folder = posixpath.dirname(name)
        return posixpath.join(folder, ref) if folder else ref

    def _obj(self, name: str, path: Path) -> None:
        obj_folder = posixpath.dirname(name)
        libs: List[str] = []
        with open(path, "rb") as f:
            for raw in f:
                line = raw.strip()
                if line.startswith(b"mtllib") and line[6:7] in (b" ", b"\t"):
                    libs += line[6:].decode("utf-8", "replace").split()
        found = False
        for lib in libs:
            lib_name = check_name(self._beside(name, lib), f"{name}: mtllib {lib}")
            if (self.root / lib_name).is_file():
                found = True
                self.add(lib_name, f"{name}: mtllib {lib}")
                self._mtl(lib_name, obj_folder)
        if libs and not found:
            raise AssetError(f"{name}: mtllib", f"none of its material libraries ({', '.join(libs)}) is in "
                                                f"{self.root / obj_folder}")

    def _mtl(self, name: str, obj_folder: str) -> None:
        with open(self.root / name, "rb") as f:
            for number, raw in enumerate(f, 1):
                tokens = raw.decode("utf-8", "replace").split()
                if not tokens or tokens[0].lower() not in _MTL_TEXTURES:
                    continue
                texture: Optional[str] = None
                i = 1
                while i < len(tokens):
                    t = tokens[i]
                    if t in _MTL_OPTION_ARGS:
                        n = _MTL_OPTION_ARGS[t]
                        i += 1
                        if n == 3:  # up to three numbers
                            while n and i < len(tokens) and _NUMBER.match(tokens[i]):
                                i, n = i + 1, n - 1
                        else:
                            i += n
                        continue
                    texture = t
                    i += 1
                if texture:
                    # Texture names are relative to the OBJ's folder (as the importer reads them).
                    ref = posixpath.join(obj_folder, texture) if obj_folder else texture
                    self.add(ref, f"{name}:{number}: {tokens[0]}", optional_backslash=True)

    @staticmethod
    def _read_json(name: str, path: Path) -> Mapping[str, Any]:
        try:
            with open(path, "rb") as f:
                doc = json.loads(f.read().decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            raise AssetError(name, f"not a glTF JSON document: {e}") from None
        if not isinstance(doc, dict):
            raise AssetError(name, "not a glTF JSON document: the top level is not an object")
        return doc

    @staticmethod
    def _glb_json(name: str, path: Path) -> Mapping[str, Any]:
        with open(path, "rb") as f:
            header = f.read(20)
            if len(header) < 20:
                raise AssetError(name, "not a GLB file: shorter than its header")
            magic, version, _length, chunk_length, chunk_type = struct.unpack("<4sIIII", header)
            if magic != b"glTF" or version != 2 or chunk_type != 0x4E4F534A:  # "JSON"
                raise AssetError(name, "not a glTF 2.0 binary file (bad magic, version or first chunk)")
            if chunk_length > path.stat().st_size:
                raise AssetError(name, "GLB JSON chunk runs past the end of the file")
            chunk = f.read(chunk_length)
        try:
            doc = json.loads(chunk.decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            raise AssetError(name, f"GLB JSON chunk is not JSON: {e}") from None
        if not isinstance(doc, dict):
            raise AssetError(name, "GLB JSON chunk is not an object")
        return doc

    def _gltf(self, name: str, path: Path, doc: Mapping[str, Any]) -> None:
        for section in ("buffers", "images"):
            entries = doc.get(section)
            if not isinstance(entries, list):
                continue
            for i, entry in enumerate(entries):
                uri = entry.get("uri") if isinstance(entry, dict) else None
                if not isinstance(uri, str) or not uri or uri.startswith("data:"):
                    continue
                where = f"{name}: /{section}/{i}/uri"
                if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", uri) and not re.match(r"^[A-Za-z]:[\\/]", uri):
                    raise AssetError(where, f"'{uri}': only data: URIs and files beside the model are sent "
                                            "with a scene")
                self.add(self._beside(name, unquote(uri)), where)


def find_assets(scene: Mapping[str, Any], root: PathLike) -> Dict[str, Path]:
    """Every file a scene references, with its dependencies: ``{manifest name: local path}``.

    ``root`` is the folder the scene's ``file`` values are relative to (the scene file's folder). Names
    already in the scene's ``assets`` map are taken as given and not looked for. Raises
    :class:`AssetError` (with the pointer of the reference) for a file that is missing, leaves ``root``,
    or is referenced by a URI scheme the server does not resolve.
    """
    finder = _Finder(Path(root))
    given = scene.get("assets") if isinstance(scene, dict) else None
    given = given if isinstance(given, dict) else {}
    for pointer, value in scene_file_fields(scene):
        name = check_name(value, pointer)
        if name in given or value in given:
            continue
        finder.add(value, pointer)
        # The scene's own spelling too ("./car.glb"), so the server finds the name as the scene writes it.
        if value != name and ".." not in value.replace("\\", "/").split("/"):
            finder.files[value] = finder.files[name]
    return finder.files
