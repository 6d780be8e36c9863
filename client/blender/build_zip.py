#!/usr/bin/env python3
"""Builds the installable add-on: lucent_render.zip with the Python client inside it.

    python3 client/blender/build_zip.py [OUT.zip]      (default: client/blender/dist/lucent_render.zip)

Install it in Blender with Edit > Preferences > Add-ons > Install..., or
`blender -b --python-expr "import bpy; bpy.ops.preferences.addon_install(filepath='OUT.zip')"`.
The zip holds lucent_render/ and, as lucent_render/vendor/lucent_client/, a copy of client/python's
package (the add-on imports it from there; loaded from the repository folder it uses client/python).
"""
import os
import sys
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.join(HERE, "lucent_render")
CLIENT = os.path.join(HERE, "..", "python", "lucent_client")


def files(folder, prefix):
    for root, dirs, names in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d not in ("__pycache__", "vendor"))
        for name in sorted(names):
            if name.endswith((".pyc", ".pyo")):
                continue
            path = os.path.join(root, name)
            yield path, os.path.join(prefix, os.path.relpath(path, folder))


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "dist", "lucent_render.zip")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for path, arc in files(ADDON, "lucent_render"):
            z.write(path, arc)
        z.writestr("lucent_render/vendor/__init__.py", "# The Python client, copied by build_zip.py\n")
        for path, arc in files(CLIENT, "lucent_render/vendor/lucent_client"):
            z.write(path, arc)
    print(out)


if __name__ == "__main__":
    main()
