"""uwcover/bundled.py and ``uwcover scenes``: the scenes that ship with the package, by name.
(tests/test_packaging.py checks the same names from an installed wheel.)"""
from __future__ import annotations

import argparse

import pytest

from tests.conftest import ROOT, SCENES
from uwcover import bundled
from uwcover.cli import scenes as scenes_cli
from uwcover.scene import load_scene

EXPECTED = ["cave", "cove", "georgia", "harbour", "harbour-ranges", "kelp", "narrow-passage", "paper",
            "paper-open", "rocks", "seabed", "shallow", "survey-budget", "tidal-channel", "wreck"]


def test_a_checkout_reads_its_scenes_folder_in_place():
    assert bundled.folder() == SCENES
    assert bundled.names() == EXPECTED  # sorted, the sweep file left out
    assert bundled.resolve("paper") == SCENES / "paper.toml"
    assert bundled.resolve("paper.toml") == SCENES / "paper.toml"
    assert bundled.resolve("paper.sweep") == SCENES / "paper.sweep.toml"


@pytest.mark.parametrize("name", ["nope", "meshes/rock", "../pyproject", "", "paper.sweep.toml.toml"])
def test_unknown_names_list_the_known_ones(name):
    with pytest.raises(LookupError, match=r"no bundled scene .*; bundled scenes: cave, cove, georgia, harbour,"):
        bundled.resolve(name)


@pytest.mark.parametrize("name", EXPECTED)
def test_every_bundled_scene_loads_with_its_meshes_and_grids(name):
    scene = load_scene(bundled.resolve(name))
    assert scene.name == name


def test_every_scene_says_what_it_is():
    for name in bundled.names():
        text = bundled.summary(name)
        assert text and not text.startswith("#") and len(text) < 100, (name, text)
    assert bundled.summary("paper-open").startswith("Section 4.1 of the paper")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uwcover")
    scenes_cli.add_parser(p.add_subparsers(dest="command"))
    return p


def test_the_scenes_command_lists_one_line_each(capsys):
    args = _parser().parse_args(["scenes"])
    assert args.func(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == EXPECTED
    assert all(bundled.summary(n) in line for n, line in zip(EXPECTED, lines))
    args = _parser().parse_args(["scenes", "--paths"])
    assert args.func(args) == 0
    assert f"({SCENES / 'rocks.toml'})" in capsys.readouterr().out


def test_the_scenes_command_prints_a_path_or_one_line_of_error(capsys):
    args = _parser().parse_args(["scenes", "narrow-passage"])
    assert args.func(args) == 0
    assert capsys.readouterr().out == f"{SCENES / 'narrow-passage.toml'}\n"
    args = _parser().parse_args(["scenes", "atlantis"])
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("uwcover: no bundled scene 'atlantis'")


def test_bundled_is_plain_plumbing():
    """Standard library only, so any layer (and the scene loader) may use it."""
    source = (ROOT / "uwcover" / "bundled.py").read_text()
    assert "import uwcover" not in source and "from uwcover" not in source
