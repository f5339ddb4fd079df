"""The acoustic link budget: the engine's formulas (uwcover.algorithm.acoustics) against
published values and hand arithmetic, and against the verifier's own implementation
(uwcover_verify.acoustics)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import uwcover_verify.acoustics as V
from uwcover.algorithm import acoustics as A
from uwcover.scene.model import Acoustics


# Thorp's coefficient as published: about 0.07 dB/km at 1 kHz, 1.2 dB/km at 10 kHz and
# 34 dB/km at 100 kHz (the "about 1.2 dB/km"; Stojanovic 2007, Fig. 1).
@pytest.mark.parametrize("f, published, tol", [(1.0, 0.069, 0.003), (10.0, 1.19, 0.02),
                                                (100.0, 34.1, 0.5)])
def test_thorp_published(f, published, tol):
    assert abs(float(A.thorp_db_per_km(f)) - published) <= tol
    assert abs(V.thorp(f) - published) <= tol


def test_thorp_hand_terms_at_10_khz():
    # 0.11*100/101 + 44*100/4200 + 2.75e-4*100 + 0.003, term by term
    hand = 0.108911 + 1.047619 + 0.0275 + 0.003
    assert abs(float(A.thorp_db_per_km(10.0)) - hand) < 1e-5


def ainslie_mccolm(f, t, s, depth_m, ph):
    """Ainslie and McColm's (1998) simplified fit to Francois-Garrison [dB/km], an independent
    published formula, written here for the comparison."""
    z = depth_m / 1000.0
    f1 = 0.78 * math.sqrt(s / 35) * math.exp(t / 26)
    f2 = 42 * math.exp(t / 17)
    return (0.106 * f1 * f * f / (f * f + f1 * f1) * math.exp((ph - 8) / 0.56)
            + 0.52 * (1 + t / 43) * (s / 35) * f2 * f * f / (f * f + f2 * f2) * math.exp(-z / 6)
            + 0.00049 * f * f * math.exp(-(t / 27 + z / 17)))


# Ainslie and McColm state their fit within about 10 % of Francois-Garrison from 100 Hz to
# 1 MHz; at these points the two agree within 5 %.
@pytest.mark.parametrize("f, t, s, d, ph", [(10.0, 10.0, 35.0, 0.0, 8.0), (50.0, 10.0, 35.0, 0.0, 8.0),
                                            (10.0, 4.0, 35.0, 1000.0, 8.0), (25.0, 25.0, 35.0, 50.0, 8.1)])
def test_francois_garrison_against_ainslie_mccolm(f, t, s, d, ph):
    fg = float(A.francois_garrison_db_per_km(f, t, s, d, ph))
    am = ainslie_mccolm(f, t, s, d, ph)
    assert abs(fg - am) <= 0.05 * am


def test_francois_garrison_near_thorp_in_cold_deep_water():
    # Thorp fitted cold (about 4 deg C) water at about 1 km: the two agree within 20 % there.
    fg = float(A.francois_garrison_db_per_km(10.0, 4.0, 35.0, 1000.0, 8.0))
    assert abs(fg - float(A.thorp_db_per_km(10.0))) <= 0.2 * fg


# Wenz noise by hand, f = 10 kHz, s = 0.5, w = 0: turbulence 17 - 30 = -13 dB; shipping
# 40 + 26 - 60 log10(10.03) = 5.922 dB; wind 50 + 20 - 40 log10(10.4) = 29.319 dB;
# thermal -15 + 20 = 5 dB; power sum 10 log10(10^-1.3 + 10^0.5922 + 10^2.9319 + 10^0.5).
WENZ_HAND = [
    (10.0, 0.5, 0.0, 10 * math.log10(10 ** -1.3 + 10 ** 0.59219 + 10 ** 2.93187 + 10 ** 0.5)),
    # f = 1 kHz, s = 1, w = 10 m/s: turbulence 17; shipping 40 + 10 + 0 - 60 log10(1.03)
    # = 49.230; wind 50 + 7.5 sqrt(10) + 0 - 40 log10(1.4) = 67.871; thermal -15.
    (1.0, 1.0, 10.0, 10 * math.log10(10 ** 1.7 + 10 ** 4.9230 + 10 ** 6.7871 + 10 ** -1.5)),
    # f = 0.1 kHz, s = 0, w = 0: turbulence 17 + 30 = 47; shipping 30 - 26 - 60 log10(0.13)
    # = 57.163; wind 50 - 20 - 40 log10(0.5) = 42.041; thermal -35.
    (0.1, 0.0, 0.0, 10 * math.log10(10 ** 4.7 + 10 ** 5.7163 + 10 ** 4.2041 + 10 ** -3.5)),
]


@pytest.mark.parametrize("f, s, w, hand", WENZ_HAND)
def test_wenz_noise_by_hand(f, s, w, hand):
    assert abs(float(A.noise_db(f, s, w)) - hand) < 0.01
    assert abs(V.wenz_noise(f, s, w) - hand) < 0.01


def test_wind_and_shipping_raise_noise():
    assert float(A.noise_db(1.0, 1.0, 0.0)) > float(A.noise_db(1.0, 0.0, 0.0)) + 5.0
    assert float(A.noise_db(10.0, 0.5, 15.0)) > float(A.noise_db(10.0, 0.5, 0.0)) + 10.0


def test_link_budget_hand_margin():
    """SL 100 dB, DT 10 dB, 10 kHz, k = 1.5, Thorp, s = 0.5, w = 0, d = 1000 m:
    TL = 15 * 3 + 1.187 = 46.187 dB, NL = 29.355 dB (above), margin = 100 - 46.187 - 29.355
    - 10 = 14.458 dB."""
    model = Acoustics(frequency_khz=10.0, source_level_db=100.0, detection_threshold_db=10.0)
    hand = 14.458
    assert abs(float(A.margin_db(model, 1000.0)) - hand) < 0.1
    got = V.link_margins(model, np.array([[0.0, 0.0, 10.0]]), np.array([[600.0, 800.0, 10.0]]))
    assert abs(float(got[0]) - hand) < 0.1


MODELS = [Acoustics(10.0, 140.0, 12.0),
          Acoustics(25.0, 160.0, 5.0, spreading=2.0, shipping=0.9, wind_mps=12.0),
          Acoustics(3.0, 130.0, 0.0, spreading=1.0, absorption="francois-garrison",
                    temperature_c=25.0, salinity_ppt=33.0, ph=8.2),
          Acoustics(40.0, 170.0, 20.0, absorption="francois-garrison", temperature_c=2.0)]


@pytest.mark.parametrize("model", MODELS)
def test_engine_and_verifier_agree(model):
    rng = np.random.default_rng(7)
    a = rng.uniform([0, 0, 0], [2000, 2000, 3000], size=(200, 3))
    b = rng.uniform([0, 0, 0], [2000, 2000, 3000], size=(200, 3))
    d = np.linalg.norm(b - a, axis=1)
    engine = A.margin_db(model, d, 0.5 * (a[:, 2] + b[:, 2]))
    assert np.max(np.abs(engine - V.link_margins(model, a, b))) < 1e-9
    # and the noise and absorption alone, over the band
    for f in (0.1, 0.5, 2.0, 10.0, 70.0, 400.0):
        assert abs(float(A.noise_db(f, model.shipping, model.wind_mps))
                   - V.wenz_noise(f, model.shipping, model.wind_mps)) < 1e-9
        assert abs(float(A.thorp_db_per_km(f)) - V.thorp(f)) < 1e-9
        z = np.array([0.0, 500.0, 4000.0])
        assert np.max(np.abs(A.francois_garrison_db_per_km(f, 12.0, 34.0, z, 7.9)
                             - V.francois_garrison(f, 12.0, 34.0, z, 7.9))) < 1e-9


@pytest.mark.parametrize("model", MODELS)
def test_closing_range_is_the_root(model):
    r = A.closing_range_m(model, depth_m=100.0)
    assert r > 1.0
    assert float(A.margin_db(model, r, 100.0)) >= 0.0
    assert float(A.margin_db(model, r * (1 + 1e-9), 100.0)) < 0.0


def test_closing_range_edges():
    # A budget that fails at 1 mm closes nowhere; a huge one is capped at the limit.
    assert A.closing_range_m(Acoustics(10.0, 0.0, 200.0)) == 0.0
    assert A.closing_range_m(Acoustics(10.0, 300.0, -200.0), limit_m=5000.0) == 5000.0


def test_margin_mutation_is_caught():
    """A verifier that forgot the absorption term would be off by a d / 1000 dB: the
    comparison above sees it (1.19 dB at 1 km, 10 kHz)."""
    model = Acoustics(10.0, 140.0, 12.0)
    a, b = np.zeros((1, 3)), np.array([[1000.0, 0.0, 0.0]])
    wrong = V.link_margins(model, a, b) + float(A.thorp_db_per_km(10.0))
    assert abs(float(wrong[0] - A.margin_db(model, 1000.0))) > 1.0


def test_capped_link_range():
    model = Acoustics(25.0, 150.0, 47.0, wind_mps=10.0)  # closes out to about 1.57 km
    r = A.closing_range_m(model)
    assert 1500.0 < r < 1650.0
    assert A.capped_link_range(100.0, model) == 100.0
    assert A.capped_link_range(5000.0, model) == pytest.approx(r, rel=1e-9)
    assert A.capped_link_range(5000.0, None) == 5000.0
    # deeper water absorbs less (Francois-Garrison): the shallow cap is the smaller
    fg = Acoustics(40.0, 150.0, 47.0, absorption="francois-garrison")
    assert A.closing_range_m(fg, 0.0) < A.closing_range_m(fg, 3000.0)
