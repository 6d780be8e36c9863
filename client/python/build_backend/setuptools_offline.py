"""PEP 517 build backend for lucent-client: setuptools, found without a package index.

pip builds a package in an isolated environment into which it installs the `requires` of pyproject.toml
(and what the backend asks for, setuptools asks for `wheel`) from an index; offline that fails even
though both are installed. This shim declares no requirements and, when setuptools or wheel is not
importable inside the isolated build, appends the places a Debian machine or a fresh venv keeps them:
the interpreter's own site-packages (a venv made by `python3 -m venv` has setuptools up to Python 3.11),
Debian's dist-packages (python3-setuptools, python3-wheel) and Debian's wheels of them
(/usr/share/python-wheels). The build itself is setuptools', unchanged.
"""
import glob
import importlib
import os
import sys
import sysconfig


def _places():
    paths = sysconfig.get_paths()
    out = [paths["purelib"], paths["platlib"]]
    ver = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    # The base interpreter's (Debian's) folders, seen from inside a venv.
    for base in dict.fromkeys((sys.base_prefix, "/usr")):
        out += [os.path.join(base, "lib", "python3", "dist-packages"), os.path.join(base, "lib", ver, "site-packages"),
                os.path.join(base, "local", "lib", ver, "dist-packages")]
    return out


def _importable(module):
    try:
        importlib.import_module(module)
        return True
    except ImportError:
        return False


def _provide(module):
    """Makes `module` importable from a place on this machine; False when there is none."""
    if _importable(module):
        return True
    wheels = sorted(glob.glob(f"/usr/share/python-wheels/{module}-*.whl"), reverse=True)
    for path in _places() + wheels:
        if path in sys.path or not (path.endswith(".whl") or os.path.isdir(os.path.join(path, module))):
            continue
        sys.path.append(path)
        importlib.invalidate_caches()
        if _importable(module):
            return True
        sys.path.remove(path)
    return False


if not _provide("setuptools"):
    raise ImportError("lucent-client builds with setuptools, and none was found: install python3-setuptools "
                      "(Debian) or `pip install setuptools`, then retry")

# setuptools < 70 builds wheels with the `wheel` package; each hook runs in a fresh process.
_provide("wheel")

from setuptools import build_meta as _meta  # noqa: E402
from setuptools.build_meta import *  # noqa: E402,F401,F403


def _still_needed(requirements):
    # "wheel" (setuptools < 70) and the like: satisfied from this machine when possible, so pip has
    # nothing to fetch; anything not found is passed on to pip as usual.
    out = []
    for req in requirements:
        name = req.split(";")[0].strip()
        for sep in "<>=!~[ ":
            name = name.split(sep)[0]
        if not _provide(name.replace("-", "_")):
            out.append(req)
    return out


def get_requires_for_build_wheel(config_settings=None):
    return _still_needed(_meta.get_requires_for_build_wheel(config_settings))


def get_requires_for_build_sdist(config_settings=None):
    return _still_needed(_meta.get_requires_for_build_sdist(config_settings))


def get_requires_for_build_editable(config_settings=None):
    return _still_needed(_meta.get_requires_for_build_editable(config_settings))
