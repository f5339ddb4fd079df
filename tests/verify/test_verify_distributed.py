"""The verifier on a Dask cluster: the slabs as tasks, the same verdict bytes as one process."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from test_verify_blocks import pocket_scene, tube
from test_verify_cli import files  # noqa: F401  (the fixture: a scene file and a deployment file)
from uwcover_verify import distributed
from uwcover_verify.cli import main


@pytest.fixture(scope="module")
def client():
    """One local cluster of two single-threaded worker processes for the whole module (it
    takes a few seconds to start)."""
    with distributed.cluster(2) as c:
        yield c


def same_bytes(a, b) -> None:
    assert json.dumps(a.to_json(), indent=1) == json.dumps(b.to_json(), indent=1)
    for x, y in ((a.holes, b.holes), (a.los_holes, b.los_holes)):
        if x is None:
            assert y is None
            continue
        assert np.array_equal(x.cells, y.cells) and np.array_equal(x.component, y.component)


def test_a_passing_deployment_gives_the_same_verdict_file_byte_for_byte(files, tmp_path, client, capsys):  # noqa: F811
    _, dep_path, _ = files
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    assert main([str(dep_path), "--resolution", "3", "--json", str(one), "--block-voxels", "800"]) == 0
    address = client.scheduler.address
    code = main([str(dep_path), "--resolution", "3", "--json", str(two), "--block-voxels", "800",
                 "--scheduler", address])
    out, err = capsys.readouterr()
    assert code == 0, out + err
    assert "in 10 slabs" in out       # 20 x 20 x 20 voxels of 3 m, two x layers a slab
    assert one.read_bytes() == two.read_bytes()
    assert json.loads(two.read_text())["passed"] is True


def test_holes_across_slab_faces_are_the_same_on_the_cluster(client):
    # The tube's one gap spans x = 25 .. 35: 11 one-layer slabs, each its own piece, joined
    # across 10 faces on the client.
    sc, dep = tube()
    one = verify.check(dep, sc, resolution=1.0, block_voxels=100)
    seen = []
    two = verify.check(dep, sc, resolution=1.0, block_voxels=100, client=client,
                       progress=lambda stage, f: seen.append((stage, f)))
    assert two.blocks == 60 and not two.passed
    (hole,) = two.holes.holes
    assert (hole.bbox_min[0], hole.bbox_max[0]) == (25.0, 35.0)
    same_bytes(one, two)
    # Progress once a slab, in order of completion: 60 steps ending at the whole.
    fractions = [f for stage, f in seen if stage == "slabs"]
    assert fractions[1:] == [k / 60 for k in range(1, 61)]


def test_reachability_and_a_sealed_pocket_across_slabs_on_the_cluster(client):
    sc, dep = pocket_scene()   # the U of free space and the sealed pocket spanning slabs
    one = verify.check(dep, sc, resolution=1.0, coarse=True, block_voxels=4 * 40 * 40)
    two = verify.check(dep, sc, resolution=1.0, coarse=True, block_voxels=4 * 40 * 40, client=client)
    assert two.checks["reachability"].figures["unreachable_pockets"] == 1
    same_bytes(one, two)


def test_workers_run_on_a_cluster_of_that_many_closed_after(client, monkeypatch):
    # The module's cluster stands in for the one workers=N starts (each start costs seconds;
    # the fixture itself starts and closes one through the same verify.distributed.cluster).
    import contextlib

    asked = []

    @contextlib.contextmanager
    def fake(workers=None, scheduler=None):
        asked.append(("open", workers, scheduler))
        yield client
        asked.append(("closed",))

    monkeypatch.setattr(distributed, "cluster", fake)
    sc, dep = tube()
    one = verify.check(dep, sc, resolution=2.0, los=False, block_voxels=5 * 5 * 10)
    two = verify.check(dep, sc, resolution=2.0, los=False, block_voxels=5 * 5 * 10, workers=3)
    assert asked == [("open", 3, None), ("closed",)]
    same_bytes(one, two)
    verify.check(dep, sc, resolution=2.0, los=False, workers=0)      # 0: this process
    assert len(asked) == 2
    with pytest.raises(ValueError, match="workers"):
        verify.check(dep, sc, resolution=2.0, workers=-1)


def test_a_scheduler_nobody_runs_is_exit_2_in_one_line(files, monkeypatch, capsys):  # noqa: F811
    _, dep_path, _ = files
    monkeypatch.setattr(distributed, "CONNECT_TIMEOUT_S", 1)
    code = main([str(dep_path), "--resolution", "3", "--scheduler", "tcp://127.0.0.1:9"])
    out, err = capsys.readouterr()
    assert code == 2
    (line,) = err.strip().splitlines()
    assert line.startswith("verify: --scheduler: no Dask scheduler answered at tcp://127.0.0.1:9 within 1 s")


def test_workers_without_dask_distributed_name_the_extra(files, monkeypatch, capsys):  # noqa: F811
    _, dep_path, _ = files
    monkeypatch.setitem(sys.modules, "distributed", None)   # import distributed -> ImportError
    code = main([str(dep_path), "--resolution", "3", "--workers", "2"])
    out, err = capsys.readouterr()
    assert code == 2
    (line,) = err.strip().splitlines()
    assert "pip install 'uwcover[study]'" in line


def test_obstacles_survive_a_pickle():
    import pickle

    sc = vcases.scene(obstacles=[vcases.sphere((20, 20, 20), 5.0)])
    from uwcover_verify.geometry import Obstacles

    obs = Obstacles.from_scene(sc)
    copy = pickle.loads(pickle.dumps(obs))
    pts = np.array([[20.0, 20.0, 20.0], [20.0, 20.0, 26.0], [23.0, 20.0, 20.0]])
    assert copy.contains(pts).tolist() == [True, False, True]
    assert np.array_equal(copy.origin, obs.origin)
