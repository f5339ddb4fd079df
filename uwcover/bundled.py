"""The scenes that ship with uwcover, by name.

    uwcover.bundled.names()            # ['georgia', 'narrow-passage', 'paper', 'paper-open', ...]
    uwcover.bundled.resolve("paper")   # Path of paper.toml, with its meshes/ and grids/ beside it

An installed wheel carries the repository's ``scenes/`` folder as package data,
``uwcover/scenes/`` (the build step in ``setup.py``). A checkout or an editable install has no
copy: the scenes are the checkout's ``scenes/`` folder, read in place. Sweep files
(``*.sweep.toml``) ship too and resolve by their name (``paper.sweep``) but are not scenes, so
:func:`names` leaves them out. Standard library only.
"""
from __future__ import annotations

from pathlib import Path

SWEEP_SUFFIX = ".sweep"


class UnknownScene(LookupError):
    """No bundled scene has that name; ``str(err)`` is one line listing the names."""

    def __init__(self, name: str, known: list[str]):
        self.name = name
        self.known = known
        super().__init__(f"no bundled scene {name!r}; bundled scenes: {', '.join(known) or 'none'}")


def folder() -> Path:
    """The folder of the bundled scenes: ``uwcover/scenes/`` in an installed wheel, else the
    ``scenes/`` folder of the checkout this package was imported from. ``FileNotFoundError``
    when neither exists (an install that lost its package data)."""
    here = Path(__file__).resolve().parent
    packaged = here / "scenes"
    if packaged.is_dir():
        return packaged
    checkout = here.parent / "scenes"
    if checkout.is_dir() and (here.parent / "pyproject.toml").is_file():
        return checkout
    raise FileNotFoundError(f"uwcover's bundled scenes are missing: neither {packaged} nor a checkout's "
                            f"scenes/ folder exists; reinstall uwcover")


def _files() -> dict[str, Path]:
    files = {p.name.removesuffix(".toml"): p for p in folder().glob("*.toml") if p.is_file()}
    return dict(sorted(files.items()))


def names() -> list[str]:
    """Names of the bundled scenes (file names without ``.toml``), sorted; sweep files left out."""
    return [n for n in _files() if not n.endswith(SWEEP_SUFFIX)]


def resolve(name: str) -> Path:
    """The path of bundled scene ``name`` (``paper``; ``paper.toml`` also works; a sweep by its
    name, ``paper.sweep``). Raises :class:`UnknownScene` (a ``LookupError``) for any other name."""
    files = _files()
    key = str(name).removesuffix(".toml")
    if key not in files or "/" in key or "\\" in key:
        raise UnknownScene(str(name), names())
    return files[key]


def scene_file(arg: str | Path) -> Path:
    """A command line's scene argument as a path: the file when it exists (or when the text is
    a path, with a folder in it), else the bundled scene of that name. Raises
    :class:`UnknownScene` when it is neither; an install without its scenes gives the path
    back, for the loader to name."""
    path = Path(arg)
    text = str(arg)
    if path.exists() or "/" in text or "\\" in text:
        return path
    try:
        return resolve(text)
    except FileNotFoundError:
        return path


def description(name: str) -> str:
    """The first sentence of the scene file's leading comment, whole (it may run over several
    comment lines: they are joined), or ``""``. ``uwcover scenes`` prints it."""
    words: list[str] = []
    for line in resolve(name).read_text(encoding="utf-8").splitlines():
        text = line.lstrip("#").strip() if line.startswith("#") else ""
        if not text:  # the end of the comment, or of its first paragraph
            if words:
                break
            if not line.startswith("#"):
                return ""
            continue
        words.append(text)
        sentence = _first_sentence(" ".join(words))
        if sentence is not None:
            return sentence
    return " ".join(words)


def _first_sentence(text: str) -> str | None:
    """``text`` up to its first full stop that ends a sentence (a ``.`` at the end or before a
    space: ``49.1857`` and ``cave.stl`` go on), or ``None``."""
    for i, ch in enumerate(text):
        if ch == "." and (i + 1 == len(text) or text[i + 1] == " "):
            return text[:i + 1]
    return None


def summary(name: str) -> str:
    """The first line of the scene file's leading comment (what the scene is), or ``""``."""
    for line in resolve(name).read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            return ""
        text = line.lstrip("#").strip()
        if text:
            return text
    return ""
