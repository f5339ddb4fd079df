"""Localization error figures, per hop count and per method, and the threshold."""
from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import pytest

import uwcover_verify as verify
import vcases

ROOT = Path(__file__).resolve().parents[2]
VERDICT_SCHEMA = json.loads((ROOT / "uwcover_verify/schemas/verdict-1.schema.json").read_text())

SC = vcases.scene(hi=(60, 40, 20), ships=((5, 10, 5),))  # the first robot at its drop point
POS = [(5, 10, 5), (20, 10, 5), (35, 10, 5)]
# A fourth robot 12 m from robot 1 and more than 16 m from robots 0 and 2: at hop 2 too.
POS4 = POS + [(20, 22, 5)]


def chain(errors):
    est = [(p[0] + e, p[1], p[2]) for p, e in zip(POS, errors)]
    return vcases.deployment(POS, [16.0] * 3, estimates=est)


def with_methods(errors: dict[str, list[tuple[float, float, float]]]):
    """Robots at POS4, ``estimate`` exact, and ``estimates[m]`` = position + errors[m][k]."""
    dep = vcases.deployment(POS4, [16.0] * 4, estimates=POS4)
    for k, rec in enumerate(dep.robots):
        rec.estimates = {m: [p + d for p, d in zip(POS4[k], off[k])] for m, off in errors.items()}
    return dep


def test_error_figures_and_hops():
    v = verify.check(chain([0.0, 1.0, 2.0]), SC, resolution=4.0, los=False)
    loc = v.checks["localization"]
    f = loc.figures
    assert loc.status == "pass"
    assert f["robots"] == 3 and f["mean_m"] == pytest.approx(1.0, abs=1e-12)
    assert f["rms_m"] == pytest.approx(math.sqrt(5 / 3), abs=1e-12)
    assert f["max_m"] == pytest.approx(2.0, abs=1e-12) and f["worst_robot"] == 2
    one = {"robots": 1, "mean_m": 0.0, "rms_m": 0.0, "median_m": 0.0, "max_m": 0.0}
    assert f["by_hops"] == {"0": one,
                            "1": {k: pytest.approx(1.0 if k != "robots" else 1, abs=1e-12) for k in one},
                            "2": {k: pytest.approx(2.0 if k != "robots" else 1, abs=1e-12) for k in one}}
    assert "methods" not in f  # a record without estimates by method


def test_each_method_and_each_hop_as_built():
    zero = [(0.0, 0.0, 0.0)] * 4
    # literal: robot k off by k metres in x; chain: 0.5 m in z at hops >= 1; cooperative exact.
    built = {"literal": [(float(k), 0.0, 0.0) for k in range(4)],
             "chain": [(0.0, 0.0, 0.0), (0.0, 0.0, 0.5), (0.0, 0.0, -0.5), (0.0, 0.0, 0.5)],
             "cooperative": zero}
    base = verify.check(with_methods(built), SC, resolution=4.0, los=False).checks["localization"]
    assert base.status == "pass" and base.figures["max_m"] == 0.0
    methods = base.figures["methods"]
    assert list(methods) == ["literal", "chain", "cooperative"]
    lit = methods["literal"]
    assert lit["robots"] == 4 and lit["max_m"] == pytest.approx(3.0, abs=1e-12) and lit["worst_robot"] == 3
    assert lit["rms_m"] == pytest.approx(math.sqrt(14 / 4), abs=1e-12)
    assert lit["by_hops"]["2"] == {"robots": 2, "mean_m": pytest.approx(2.5, abs=1e-12),
                                   "rms_m": pytest.approx(math.sqrt(6.5), abs=1e-12),
                                   "median_m": pytest.approx(2.5, abs=1e-12), "max_m": pytest.approx(3.0, abs=1e-12)}
    assert methods["chain"]["by_hops"]["0"]["max_m"] == 0.0
    assert methods["chain"]["by_hops"]["2"]["max_m"] == pytest.approx(0.5, abs=1e-12)
    assert methods["cooperative"]["max_m"] == 0.0

    # Mutation: robot 3's cooperative estimate 3 m off (a 3-4-5 offset). Exactly that shows,
    # at its hop (2), and nowhere else; the other methods do not move.
    built["cooperative"] = zero[:3] + [(1.8, -2.4, 0.0)]
    loc = verify.check(with_methods(built), SC, resolution=4.0, los=False).checks["localization"]
    coop = loc.figures["methods"]["cooperative"]
    assert coop["max_m"] == pytest.approx(3.0, abs=1e-12) and coop["worst_robot"] == 3
    assert coop["rms_m"] == pytest.approx(math.sqrt(9 / 4), abs=1e-12)
    assert coop["by_hops"]["2"]["max_m"] == pytest.approx(3.0, abs=1e-12)
    assert coop["by_hops"]["2"]["median_m"] == pytest.approx(1.5, abs=1e-12)
    assert coop["by_hops"]["0"]["max_m"] == 0.0 and coop["by_hops"]["1"]["max_m"] == 0.0
    assert loc.figures["methods"]["literal"] == lit
    # Enforced on ``estimate`` only: still a pass.
    assert loc.status == "pass" and loc.figures["max_m"] == 0.0


def test_methods_in_the_summary_and_the_verdict_json():
    built = {"literal": [(0.0, 0.0, 0.0)] * 3 + [(0.0, 4.0, 0.0)],
             "cooperative": [(0.0, 0.0, 0.0)] * 3 + [(0.0, 0.0, 20.0)]}
    # los=True: a verdict with los=False does not validate (its not_applicable los_coverage
    # has no hole figures, which the schema requires of it); not this check's concern.
    v = verify.check(with_methods(built), SC, resolution=4.0, los=True)
    text = v.summary()
    assert "max by method: literal 4.000 m, cooperative 20.000 m" in text
    assert "cooperative  4 robots, max 20.000 m (robot 3)" in text
    assert "by hops, median / max [m]: 0: 0.00 / 0.00, 1: 0.00 / 0.00, 2: 10.00 / 20.00" in text
    data = json.loads(json.dumps(v.to_json()))
    jsonschema.validate(data, VERDICT_SCHEMA)
    assert data["checks"]["localization"]["figures"]["methods"]["cooperative"]["max_m"] == pytest.approx(20.0)
    assert not v.checks["localization"].failed  # 20 m off, but not on ``estimate``


def test_only_some_robots_hold_a_method():
    built = {"cooperative": [(0.0, 0.0, 0.0)] * 4}
    dep = with_methods(built)
    dep.robots[2].estimates = None
    coop = verify.check(dep, SC, resolution=4.0, los=False).checks["localization"].figures["methods"]["cooperative"]
    assert coop["robots"] == 3 and coop["by_hops"]["2"]["robots"] == 1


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


def test_methods_without_estimate_are_reported_not_enforced():
    dep = vcases.deployment(POS, [16.0] * 3)
    for rec in dep.robots:
        rec.estimates = {"cooperative": [rec.position[0] + 50.0, *rec.position[1:]]}
    loc = verify.check(dep, SC, resolution=4.0, los=False).checks["localization"]
    assert loc.status == "not_applicable" and not loc.failed
    assert loc.figures["methods"]["cooperative"]["max_m"] == pytest.approx(50.0, abs=1e-12)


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
