"""The Python API as a notebook user meets it: ``load_scene`` takes a bundled name by the
command line's rule, ``uwcover.bundled`` without its own import, ``dir(uwcover)`` for tab
completion, and the HTML tables of a run, a deployment and a verdict."""
from __future__ import annotations

import subprocess
import sys

import pytest

import uwcover
from tests.conftest import ROOT
from tests.scene_files import tiny_doc, to_toml
from uwcover.cli import main


def test_load_scene_takes_a_bundled_name_by_the_command_line_s_rule(tmp_path, monkeypatch, capsys):
    from uwcover.cli import scene_path as cli_rule

    by_name = uwcover.load_scene("paper-open")
    by_path = uwcover.load_scene(ROOT / "scenes" / "paper-open.toml")
    assert by_name.sha256 == by_path.sha256 and by_name.path == by_path.path
    assert uwcover.load_scene("paper-open.toml").sha256 == by_path.sha256
    assert cli_rule("paper-open") == by_name.path
    # A file in the current folder wins over the bundled scene of that name, on both sides.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text(to_toml(tiny_doc(name="mine")))
    assert uwcover.load_scene("paper").name == "mine" and cli_rule("paper").resolve() == tmp_path / "paper"
    with pytest.raises(uwcover.InputError) as err:
        uwcover.load_scene("atlantis")
    assert str(err.value).startswith("atlantis: no such file, and no bundled scene 'atlantis'; bundled scenes: cave,")
    assert main(["run", "atlantis", "--no-verify"]) == 2
    assert capsys.readouterr().err == f"uwcover: {err.value}\n"  # the same words


def _fresh(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          cwd=ROOT, timeout=120).stdout


def test_bundled_is_an_attribute_and_dir_lists_the_lazy_names():
    out = _fresh("import sys, uwcover; names = dir(uwcover); "
                 "print(sorted(m for m in sys.modules if m.startswith('uwcover.'))); print(names); "
                 "print(uwcover.bundled.names()[:2])")
    loaded, names, bundled = out.splitlines()
    assert eval(loaded) == ["uwcover._version"]  # dir() imports nothing
    names = eval(names)
    for name in ("load_scene", "deploy", "figure", "show", "bundled", "Deployment", "verify", "__version__"):
        assert name in names, name
    assert eval(bundled) == ["cave", "cove"]


@pytest.fixture(scope="module")
def tiny_result(tmp_path_factory):
    scene_file = tmp_path_factory.mktemp("api") / "tiny.toml"
    scene_file.write_text(to_toml(tiny_doc()))
    return uwcover.deploy(uwcover.load_scene(scene_file), resolution=4.0, repair=False)


def test_the_verdict_deployment_and_run_are_compact_html_tables(tiny_result):
    from uwcover.sinks.html import run_html

    result = tiny_result
    placed = len(result.deployment.placed())
    verdict = result.verdict._repr_html_()
    assert f"scene tiny, {placed} robots placed" in verdict
    for name, check in result.verdict.checks.items():
        word = {"pass": "pass", "fail": "FAIL", "not_applicable": "n/a"}[check.status]
        if check.status == "fail" and not check.enforced:
            word = "fail (reported, not enforced)"
        assert f"<td>{name}</td><td style='color:" in verdict and f"<b>{word}</b>" in verdict, name
    dep = result.deployment._repr_html_()
    assert f"{placed} of {len(result.deployment.robots)}" in dep and "<td style='text-align:left'>1</td>" in dep
    run = run_html(result)
    for text in ("<td style='text-align:left'>tiny (tiny.toml)</td>", f"{placed} of 6",
                 "PASS" if result.passed else "FAIL", "<table class='uwcover-verdict'>"):
        assert text in run, text


def test_a_failing_verdict_lists_its_largest_holes(tiny_result, tmp_path):
    import verify
    from uwcover.deployment import read_robots_csv

    csv = tmp_path / "one.csv"
    csv.write_text("x,y,z,r_dc\n30,30,0,50\n")  # one robot at the surface: the deep corners are holes
    verdict = verify.check(read_robots_csv(csv), tiny_result.scene, resolution=4.0, los=False)
    html = verdict._repr_html_()
    assert not verdict.passed and "<b>verify: FAIL</b>" in html and "<b>FAIL</b>" in html
    biggest = verdict.holes.holes[0]
    assert f"<td>largest hole</td><td>{biggest.volume_m3:,.1f} m<sup>3</sup></td>" in html
    assert html.count("<td>largest hole</td>") == min(5, len(verdict.holes.holes))
