"""Localization error figures, per hop count, and the threshold."""
from __future__ import annotations

import math

import pytest

import uwcover_verify as verify
import vcases

SC = vcases.scene(hi=(60, 20, 20), ships=((5, 10, 5),))  # the first robot at its drop point
POS = [(5, 10, 5), (20, 10, 5), (35, 10, 5)]


def chain(errors):
    est = [(p[0] + e, p[1], p[2]) for p, e in zip(POS, errors)]
    return vcases.deployment(POS, [16.0] * 3, estimates=est)


def test_error_figures_and_hops():
    v = verify.check(chain([0.0, 1.0, 2.0]), SC, resolution=4.0, los=False)
    loc = v.checks["localization"]
    f = loc.figures
    assert loc.status == "pass"
    assert f["robots"] == 3 and f["mean_m"] == pytest.approx(1.0, abs=1e-12)
    assert f["rms_m"] == pytest.approx(math.sqrt(5 / 3), abs=1e-12)
    assert f["max_m"] == pytest.approx(2.0, abs=1e-12) and f["worst_robot"] == 2
    assert f["by_hops"] == {"0": {"robots": 1, "mean_m": 0.0, "max_m": 0.0},
                            "1": {"robots": 1, "mean_m": pytest.approx(1.0), "max_m": pytest.approx(1.0)},
                            "2": {"robots": 1, "mean_m": pytest.approx(2.0), "max_m": pytest.approx(2.0)}}


def test_threshold_is_strict_above():
    assert verify.check(chain([0, 0, 3.0]), SC, resolution=4.0, los=False,
                        max_loc_error=3.0).checks["localization"].status == "pass"
    loc = verify.check(chain([0, 0, 3.5]), SC, resolution=4.0, los=False, max_loc_error=3.0).checks["localization"]
    assert loc.status == "fail"
    assert loc.where == [{"robot": 2, "error_m": pytest.approx(3.5), "hops": 2,
                          "position": [35.0, 10.0, 5.0], "estimate": [38.5, 10.0, 5.0]}]


def test_no_estimates_is_not_applicable_and_does_not_fail():
    v = verify.check(vcases.deployment(POS, [16.0] * 3), SC, resolution=4.0, los=False)
    assert v.checks["localization"].status == "not_applicable"
    assert "localization" not in v.failed_checks


def test_bad_parameters_raise():
    dep = chain([0, 0, 0])
    for kw in ({"resolution": 0.0}, {"hole_tolerance": -1.0}, {"max_loc_error": float("nan")}):
        with pytest.raises(ValueError):
            verify.check(dep, SC, **kw)


def test_summary_names_every_check():
    v = verify.check(chain([0, 0, 20.0]), SC, resolution=4.0, los=False)
    text = v.summary()
    assert text.splitlines()[0].startswith("verify: FAIL")
    for name in v.checks:
        assert f"  {name}" in text
    assert "localization  FAIL" in text and "max 20.000 m (robot 2)" in text
