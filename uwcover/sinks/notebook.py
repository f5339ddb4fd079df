"""A recording in a notebook: Rerun's viewer as a widget (rerun-notebook), so a user scrubs
the timeline without leaving the notebook.

``uwcover.show("runs/paper/recording.rrd")`` (or a run's result that knows its recording)
returns the widget; the notebook displays it. The viewer's code (a 67 MB WebAssembly file)
ships inside the ``rerun-notebook`` wheel. By default rerun-notebook fetches it from Rerun's
web site, which fails offline: unless ``RERUN_NOTEBOOK_ASSET`` says otherwise, it is served
from the installed wheel by a small HTTP server on this machine's localhost
(``serve-local``: right when the browser runs where the kernel runs; for a remote kernel set
``RERUN_NOTEBOOK_ASSET=inline``, which puts the viewer in the notebook itself, or a URL).
The variable is read once, when rerun-notebook is first imported.
"""
from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

#: rerun-notebook's switch for where the viewer's code comes from, and uwcover's default.
ASSET_VARIABLE, ASSET_DEFAULT = "RERUN_NOTEBOOK_ASSET", "serve-local"


def show(recording, *, width: int | str = "auto", height: int = 640):
    """Rerun's viewer widget (``rerun_notebook.Viewer``) holding ``recording``: a ``.rrd``
    path, or an object with a ``recording`` attribute that is one (a run's result). ``width``
    [px] or ``"auto"`` (the cell's width), ``height`` [px]. Raises
    :class:`~uwcover.errors.MissingExtra` without rerun-notebook (``pip install
    "rerun-sdk[notebook]"``), ``FileNotFoundError`` for a missing file."""
    from uwcover.errors import MissingExtra

    path = getattr(recording, "recording", recording)
    if path is None:
        raise ValueError("the run was not recorded: deploy(scene, record='run.rrd'), then show it")
    data = Path(path).read_bytes()
    os.environ.setdefault(ASSET_VARIABLE, ASSET_DEFAULT)
    try:
        # Its import starts the asset server and prints about it: not the user's business.
        with contextlib.redirect_stdout(io.StringIO()):
            import rerun_notebook
    except ImportError as err:
        raise MissingExtra('rerun-notebook is not installed (the viewer in a notebook needs it): '
                           'pip install "rerun-sdk[notebook]"', name="rerun_notebook") from err
    viewer = rerun_notebook.Viewer(width=width, height=height)
    viewer.send_rrd(data)
    return viewer
