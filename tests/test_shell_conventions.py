"""The shell's conventions on every command: -q prints nothing but errors, -v adds log lines
through logging, progress bars on a terminal's stderr only, shell completion, the UWCOVER_
environment defaults, help texts a shell user reads (no RST, the figure's panels counted),
and ``uwcover scenes`` with whole sentences."""
from __future__ import annotations

import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.scene_files import tiny_doc, to_toml
from uwcover.cli import main

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
ENV.pop("UWCOVER_OUT", None)
ENV.pop("UWCOVER_SCHEDULER", None)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> tuple[Path, Path]:
    """A tiny scene and its deployment (unverified, no recording, no figure)."""
    folder = tmp_path_factory.mktemp("shell")
    scene = folder / "tiny.toml"
    scene.write_text(to_toml(tiny_doc()))
    assert main(["run", str(scene), "--out", str(folder / "run"), "--no-verify", "--no-record",
                 "--no-plot", "-q"]) == 0
    return scene, folder / "run" / "deployment.json"


def _commands(scene: Path, dep: Path, tmp: Path) -> dict[str, list[str]]:
    return {
        "run": ["run", str(scene), "--out", str(tmp / "r"), "--resolution", "4", "--no-record", "--no-plot"],
        "verify": ["verify", str(dep), "--resolution", "4"],
        "plot": ["plot", str(dep), "-o", str(tmp / "f.png")],
        "scenes": ["scenes"],
        "scenes NAME": ["scenes", "paper"],
        "estimate": ["estimate", str(scene), "--seeds", "1", "--no-plan"],
        "stats": ["stats", str(scene), "--seeds", "1"],
    }


@pytest.mark.parametrize("command", ["run", "verify", "plot", "scenes", "scenes NAME", "estimate", "stats"])
def test_quiet_prints_nothing_and_loud_prints_something(command, tiny_run, tmp_path, capsys):
    scene, dep = tiny_run
    args = _commands(scene, dep, tmp_path)[command]
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert out.strip(), f"{command} prints its result without -q"
    assert main([*args, "-q"]) == 0
    out, err = capsys.readouterr()
    assert (out, err) == ("", ""), command


def test_quiet_still_prints_errors(tiny_run, capsys):
    scene, _ = tiny_run
    assert main(["verify", str(scene.parent / "none.json"), "-q"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "cannot read deployment file" in err


def test_verbose_adds_log_lines_through_logging(tiny_run, tmp_path, capsys):
    scene, dep = tiny_run
    assert main(["verify", str(dep), "--resolution", "4"]) == 0
    plain = capsys.readouterr()
    assert main(["verify", str(dep), "--resolution", "4", "-v"]) == 0
    loud = capsys.readouterr()
    assert "[uwcover_verify" not in plain.err
    logged = [line for line in loud.err.splitlines() if line.startswith("uwcover verify: [uwcover_verify.cli] ")]
    assert len(logged) >= 3 and any("voxels of 4 m" in line for line in logged)
    assert loud.out == plain.out.replace(_elapsed(plain.out), _elapsed(loud.out))  # stdout unchanged
    assert main(["run", str(scene), "--out", str(tmp_path / "v"), "--no-verify", "--no-record",
                 "--no-plot", "-v"]) == 0
    assert "uwcover run: [uwcover.cli.run] scene tiny from" in capsys.readouterr().err


def _elapsed(text: str) -> str:
    return re.search(r"verified in [0-9.]+ s", text).group(0)


def _on_a_terminal(*args: str) -> tuple[int, bytes, bytes]:
    """Run ``uwcover ARGS`` with stderr on a pseudo-terminal and stdout on a pipe."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "uwcover", *args], stdout=subprocess.PIPE,
                            stderr=slave, stdin=subprocess.DEVNULL, env=ENV, cwd=ROOT)
    os.close(slave)
    err = b""
    while True:
        try:
            chunk = os.read(master, 1 << 16)
        except OSError:  # the child closed the terminal (EIO)
            break
        if not chunk:
            break
        err += chunk
    os.close(master)
    out = proc.stdout.read()
    proc.stdout.close()
    return proc.wait(timeout=120), out, err


def test_progress_bar_with_an_eta_on_a_terminal_and_nothing_on_a_pipe(tiny_run):
    scene, dep = tiny_run
    code, out, err = _on_a_terminal("verify", str(dep), "--resolution", "4")
    assert code == 0
    assert b"verify: done" in err and b"ETA" in err and b"100%" in err
    assert out.startswith(b"verify: PASS") and b"\x1b" not in out and b"ETA" not in out
    piped = subprocess.run([sys.executable, "-m", "uwcover", "verify", str(dep), "--resolution", "4"],
                           capture_output=True, env=ENV, cwd=ROOT, timeout=120)
    assert piped.returncode == 0 and piped.stderr == b"" and piped.stdout.startswith(b"verify: PASS")
    code, out, err = _on_a_terminal("verify", str(dep), "--resolution", "4", "-q")
    assert (code, out, err) == (0, b"", b"")
    # A step that reports no progress draws no bar: an unverified run has none.
    code, out, err = _on_a_terminal("run", str(scene), "--out", str(scene.parent / "again"), "--no-verify",
                                    "--no-record", "--no-plot")
    assert code == 0 and err == b"" and b"wrote " in out


def test_the_sweep_and_study_bars_count_rows(capsys, monkeypatch):
    from uwcover.errors import Bar, _Output

    monkeypatch.setattr(_Output, "bars", True)
    with Bar("sweep: tasks", 3, counts=True) as bar:
        bar.rows([{"error": None}])
        bar.rows([{"error": "boom"}, {"error": None}])
    err = capsys.readouterr().err
    assert bar.done == 3 and bar.failed == 1
    assert "sweep: tasks (1 failed)" in err and "3/3" in err and "ETA" in err
    with Bar("plan", on=True) as bar:
        bar.text("planning 2/5: 120 lattice sites")
    assert (bar.done, bar.total) == (2, 5)
    capsys.readouterr()


def test_completion_scripts_name_every_command_and_flag():
    bash = subprocess.run([sys.executable, "-m", "uwcover", "--print-completion", "bash"],
                          capture_output=True, text=True, env=ENV, timeout=60)
    assert bash.returncode == 0 and "complete " in bash.stdout
    for word in ("run", "verify", "sweep", "scenes", "--resolution", "--certify", "--no-record", "--quiet"):
        assert word in bash.stdout, word
    zsh = subprocess.run([sys.executable, "-m", "uwcover", "--print-completion", "zsh"],
                         capture_output=True, text=True, env=ENV, timeout=60)
    assert zsh.returncode == 0 and zsh.stdout.startswith("#compdef uwcover")
    assert "--max-loc-error" in zsh.stdout  # the verifier's own flags, under uwcover verify


def test_uwcover_out_is_the_default_output_root(tiny_run, tmp_path, monkeypatch, capsys):
    scene, _ = tiny_run
    monkeypatch.setenv("UWCOVER_OUT", str(tmp_path / "root"))
    assert main(["run", str(scene), "--no-verify", "--no-record", "--no-plot"]) == 0
    assert f"wrote {tmp_path / 'root' / 'tiny' / 'deployment.json'}" in capsys.readouterr().out
    assert (tmp_path / "root" / "tiny" / "deployment.json").is_file()


def test_uwcover_scheduler_is_the_default_scheduler(monkeypatch):
    from uwcover.cli import parser
    from uwcover.cli.sweep import scheduler

    monkeypatch.setenv("UWCOVER_SCHEDULER", "tcp://10.0.0.1:8786")
    for command in ("sweep", "estimate", "stats"):
        extra = ["--out", "x.parquet"] if command == "sweep" else []
        args = parser().parse_args([command, "x.toml", *extra])
        assert scheduler(args) == "tcp://10.0.0.1:8786"
        assert scheduler(parser().parse_args([command, "x.toml", *extra, "--scheduler", "tcp://h:1"])) == "tcp://h:1"
        assert scheduler(parser().parse_args([command, "x.toml", *extra, "--workers", "2"])) is None
    monkeypatch.setenv("UWCOVER_SCHEDULER", " ")
    assert scheduler(parser().parse_args(["stats", "x.toml"])) is None


def test_help_texts_have_no_rst_and_name_the_environment(capsys):
    from uwcover.cli import parser

    p = parser()
    texts = [p.format_help()]
    sub = next(a for a in p._actions if a.dest == "command")
    texts += [command.format_help() for command in sub.choices.values()]
    assert not [t for t in texts if "``" in t or ":func:" in t or ":mod:" in t]
    assert "UWCOVER_SCHEDULER" in texts[0] and "UWCOVER_OUT" in texts[0]
    assert "UWCOVER_OUT" in sub.choices["run"].format_help()
    assert "UWCOVER_SCHEDULER" in sub.choices["sweep"].format_help()


def test_plot_help_counts_the_panels_the_figure_draws(tiny_run):
    from uwcover import deployment as dio
    from uwcover.cli import parser
    from uwcover.pipeline import load
    from uwcover.sinks.figure import figure

    scene, dep = tiny_run
    fig = figure(dio.read(dep), load(scene))
    sub = next(a for a in parser()._actions if a.dest == "command")
    text = " ".join(sub.choices["plot"].format_help().split())
    words = {7: "seven"}
    assert len(fig.axes) == 7 and f"{words[len(fig.axes)]}-panel figure" in text
    assert "four-panel" not in text and "(g)" in text


def test_scenes_lists_whole_first_sentences(capsys):
    from uwcover import bundled

    assert main(["scenes"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(bundled.names())
    assert all(line.endswith(".") for line in lines), [line for line in lines if not line.endswith(".")]
    georgia = next(line for line in lines if line.startswith("georgia "))
    # The first sentence runs over three comment lines; "49.1857" is no full stop.
    assert georgia.endswith("where the seabed slopes from 40 m (south-west corner) to 61 m (north-east corner).")
