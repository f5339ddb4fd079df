"""One build step on top of pyproject.toml: the wheel carries the top-level ``scenes/`` folder
as package data of ``uwcover`` (``uwcover/scenes/``), so ``uwcover.bundled.resolve("paper")``
works after ``pip install uwcover``.

``scenes/`` stays where it is in the repository (the scenes name their meshes and grids by
paths relative to themselves). An editable install copies nothing: ``uwcover.bundled`` reads
``scenes/`` of the checkout in place, so an edited scene is the scene that runs. The sdist
carries ``scenes/`` through MANIFEST.in, so a wheel built from the sdist has the same files.
Everything else (name, version, dependencies, entry points) is in pyproject.toml.
"""
from __future__ import annotations

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
#: What a bundled scene may need: scene and sweep files, their meshes and grids, the key docs.
#: The scripts that made the meshes and grids stay in the repository.
SCENE_FILES = ("*.toml", "README.md", "meshes/*.stl", "meshes/*.obj", "meshes/*.ply", "meshes/*.glb",
               "meshes/*.dae", "meshes/*.npy", "meshes/*.npz", "grids/*.npy",
               "meshes/README.md", "grids/*.npz", "grids/*.tif", "grids/*.nc", "grids/*.xyz")


class build_py_with_scenes(build_py):
    """``build_py`` that also copies ``scenes/`` to ``uwcover/scenes/`` in the build tree."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):  # the checkout's scenes/ is read in place
            return
        for source, target in self._scene_files():
            self.mkpath(str(target.parent))
            self.copy_file(str(source), str(target), preserve_mode=False)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode)
        if getattr(self, "editable_mode", False):
            return outputs
        return outputs + [str(target) for _, target in self._scene_files()]

    def _scene_files(self) -> list[tuple[Path, Path]]:
        src = HERE / "scenes"
        files = sorted({f for pattern in SCENE_FILES for f in src.glob(pattern) if f.is_file()})
        return [(f, Path(self.build_lib, "uwcover", "scenes", f.relative_to(src))) for f in files]


setup(cmdclass={"build_py": build_py_with_scenes})
