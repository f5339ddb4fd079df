"""uwcover_verify: the independent verifier of underwater sensor-network deployments (documented
as ``verify``, an alias of this package: see :mod:`verify`).

It shares no logic with the deployment engine: from ``uwcover`` it reads only the two file
formats (``uwcover.scene``, ``uwcover.deployment``) and loads Open3D through
``uwcover.geometry._open3d``. It voxelises the scene's free space, builds its own ray-casting queries on
the obstacle meshes and judges a deployment: geometric and line-of-sight coverage, reachable
free space, connectivity, localization error and path safety. The voxel checks run in slabs
of whole x layers (``block_voxels``, :mod:`verify.blocks`), so memory stays bounded on a big
site and the verdict is the whole grid's; Open3D sees coordinates in a local frame at the
workspace's minimum corner (:mod:`verify.geometry`), so a site at UTM coordinates gets the
verdict it would get at the origin.

    verdict = verify.check(deployment, scene, resolution=1.0)
    verdict.passed, verdict.summary(), verdict.to_json()
"""
from uwcover_verify.assertions import assert_no_holes
from uwcover_verify.check import check
from uwcover_verify.holes import Hole, HoleSet
from uwcover_verify.verdict import CheckResult, Verdict

__all__ = ["CheckResult", "Hole", "HoleSet", "Verdict", "assert_no_holes", "check"]
