"""crosslight's build: the metadata is in pyproject.toml; this file adds the compiled modules.

With ``CROSSLIGHT_COMPILE=1`` (``make`` sets it, after the dependencies are installed, with
``--no-build-isolation``: mypyc type-checks against them) the modules listed in
``crosslight._native.COMPILED`` are compiled with mypyc into C extensions, and a manifest of
the hashes of their sources and of the crosslight modules they import is written beside
them; crosslight loads an extension only while its manifest matches the sources. Without it
the build is pure Python.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

from setuptools import setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
PACKAGE = HERE / "src" / "crosslight"
MANIFEST = "_compiled.json"
# the hashes of the sources as mypyc reads them (taken before it starts: a source edited
# while the build runs then reads as stale, never as compiled)
_DIGESTS: dict[str, str] = {}


def compiled_modules() -> list[str]:
    """``COMPILED`` of crosslight/_native.py, read from its source (nothing imported)."""
    tree = ast.parse((PACKAGE / "_native.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "COMPILED" for t in node.targets
        ):
            return [str(m) for m in ast.literal_eval(node.value)]
    raise RuntimeError("crosslight/_native.py defines no COMPILED")


def source_of(module: str) -> Path:
    return PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")


def sources_read(modules: list[str]) -> list[str]:
    """``modules`` and the crosslight modules they import: what mypyc reads to compile them
    (it can build a value of an imported module into the code, e.g. a ``Final`` constant),
    so an edit of any of them makes the build stale."""
    found = dict.fromkeys(modules)
    for module in modules:
        for node in ast.walk(ast.parse(source_of(module).read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                if name.startswith("crosslight.") and source_of(name).is_file():
                    found.setdefault(name)
    return list(found)


class BuildWithManifest(build_ext):
    """build_ext, then the manifest of what it compiled (only once every extension built)."""

    def run(self) -> None:
        super().run()
        if not self.extensions or not _DIGESTS:
            return
        target = PACKAGE if self.inplace else Path(self.build_lib) / "crosslight"
        (target / MANIFEST).write_text(json.dumps(_DIGESTS, indent=1) + "\n", encoding="utf-8")


# the setup commands that build (pip's metadata steps run dist_info or egg_info: no mypyc)
BUILDS = {"build", "build_ext", "bdist_wheel", "editable_wheel", "develop", "install"}


def ext_modules() -> list[Any]:
    if not BUILDS & set(sys.argv[1:]):
        return []
    (PACKAGE / MANIFEST).unlink(missing_ok=True)  # rewritten only by a build that compiled
    if os.environ.get("CROSSLIGHT_COMPILE") != "1":
        return []
    from mypyc.build import mypycify

    modules = compiled_modules()
    _DIGESTS.update(
        {m: hashlib.sha256(source_of(m).read_bytes()).hexdigest() for m in sources_read(modules)}
    )
    sources = [str(source_of(m).relative_to(HERE)) for m in modules]
    return list(mypycify(sources, opt_level="3"))


setup(ext_modules=ext_modules(), cmdclass={"build_ext": BuildWithManifest})
