import numpy as np
import pytest

from stormbo.storms.hyetographs import (
    SCS_TYPE_II,
    SCS_TYPES,
    lognormal_depths,
    scs_hyetograph,
    scs_peak_hour,
    scs_type_ii,
)


def test_scs_type_ii_integrates_to_the_depth_and_peaks_before_noon():
    i = scs_type_ii(82.8, duration_hours=24, step_minutes=5)
    assert i.shape == (288,)
    assert i.sum() * 5 / 60 == pytest.approx(82.8, rel=1e-12)
    peak_hour = np.argmax(i) * 5 / 60
    assert 11.75 <= peak_hour < 12.0  # the steepest segment of the mass curve
    # the mass curve at the table's own ordinates
    mass = np.concatenate([[0.0], np.cumsum(i) * 5 / 60]) / 82.8
    for hour, fraction in SCS_TYPE_II:
        assert mass[int(round(hour * 12))] == pytest.approx(fraction, abs=1e-12)
    # a 6-h storm is the same curve stretched: same depth, 4x the peak intensity
    short = scs_type_ii(82.8, duration_hours=6, step_minutes=5)
    assert short.sum() * 5 / 60 == pytest.approx(82.8, rel=1e-12)
    assert short.max() == pytest.approx(4 * scs_type_ii(82.8, 24, 20).max(), rel=1e-12)


@pytest.mark.parametrize("kwargs", [dict(step_minutes=7), dict(step_minutes=0), dict(duration_hours=-1.0),
                                    dict(depth=-1.0), dict(depth=float("nan"))])
def test_scs_type_ii_rejects_bad_input(kwargs):
    args = dict(depth=10.0, duration_hours=24.0, step_minutes=5) | kwargs
    with pytest.raises(ValueError):
        scs_type_ii(**args)


def test_lognormal_depths_match_the_stated_mean_and_std():
    d = lognormal_depths(82.8, 8.28, 200_000, seed=1)
    assert d.mean() == pytest.approx(82.8, rel=2e-3)
    assert d.std() == pytest.approx(8.28, rel=1e-2)
    assert np.array_equal(lognormal_depths(82.8, 8.28, 20, seed=1), lognormal_depths(82.8, 8.28, 20, seed=1))
    assert np.all(lognormal_depths(10.0, 0.0, 5) == pytest.approx(10.0, rel=1e-14))
    for bad in [dict(mean=0.0, std=1.0, n=3), dict(mean=1.0, std=-1.0, n=3), dict(mean=1.0, std=1.0, n=0)]:
        with pytest.raises(ValueError):
            lognormal_depths(**bad)
    with pytest.raises(ValueError):
        lognormal_depths(1.0, 0.1, 3, seed=-2)


#: A few published ordinates of the 24-h mass curves (TR-55 1986; Chow, Maidment & Mays 1988,
#: Table 14.4.1), typed in here independently of the module's tables.
PUBLISHED = {"I": [(10.0, 0.515), (12.0, 0.682), (16.0, 0.830)], "IA": [(8.0, 0.425), (12.0, 0.664), (20.0, 0.906)],
             "II": [(11.75, 0.357), (12.0, 0.663), (14.0, 0.820)], "III": [(11.5, 0.298), (12.0, 0.500), (20.0, 0.957)]}


def _steepest_hours(kind):
    """The segment ``(start, end)`` hours of the 24-h mass curve with the largest slope, from the table."""
    table = SCS_TYPES[kind]
    slopes = np.diff(table[:, 1]) / np.diff(table[:, 0])
    k = int(np.argmax(slopes))
    return table[k, 0], table[k + 1, 0]


#: The steepest slope of each 24-h curve (fraction per hour), from the published ordinates:
#: I 9.75-10 h (0.362 -> 0.515), IA 7-8 h (0.268 -> 0.425), II and III 11.75-12 h.
PUBLISHED_SLOPE = {"I": (0.515 - 0.362) / 0.25, "IA": (0.425 - 0.268) / 1.0, "II": (0.663 - 0.357) / 0.25,
                   "III": (0.500 - 0.339) / 0.25}


@pytest.mark.parametrize("kind", ["I", "IA", "II", "III"])
def test_every_scs_type_integrates_to_its_depth_and_follows_the_published_curve(kind):
    i = scs_hyetograph(3.0, kind, duration_hours=24.0, step_minutes=5)
    mass = np.concatenate([[0.0], np.cumsum(i) * 5 / 60]) / 3.0
    assert mass[-1] == pytest.approx(1.0, rel=1e-12)
    for hour, fraction in PUBLISHED[kind]:
        assert mass[int(round(hour * 12))] == pytest.approx(fraction, abs=1e-12)
    assert i == pytest.approx(scs_hyetograph(3.0, kind, 24.0, 5, window="stretch"), rel=1e-12)  # 24 h: the same
    lo, hi = _steepest_hours(kind)
    assert scs_peak_hour(kind) == (lo + hi) / 2
    # 6 h nested: the 6 h of the 24-h curve around its peak, renormalized; padded with dry steps
    short = scs_hyetograph(3.0, kind, duration_hours=6.0, step_minutes=5, n_steps=100)
    assert short.shape == (100,) and short.sum() * 5 / 60 == pytest.approx(3.0, rel=1e-12)
    assert np.all(short[:72] > 0) and np.all(short[72:] == 0)
    start = (lo + hi) / 2 * (1 - 6 / 24)  # the window, from the table alone
    table = SCS_TYPES[kind]
    window_mass = np.interp([start, start + 6.0], table[:, 0], table[:, 1])
    # its steepest 5 min hold the published steepest slope, over the window's share of the depth
    assert short.max() == pytest.approx(3.0 * PUBLISHED_SLOPE[kind] / (window_mass[1] - window_mass[0]), rel=1e-9)
    assert lo - start <= (np.argmax(short) + 0.5) * 5 / 60 <= hi - start
    with pytest.raises(ValueError, match="unknown SCS type"):
        scs_hyetograph(1.0, "IV")
    with pytest.raises(ValueError, match="shorter"):
        scs_hyetograph(1.0, kind, 6.0, 5, n_steps=71)
    with pytest.raises(ValueError, match="window"):
        scs_hyetograph(1.0, kind, 6.0, 5, window="centre")
    assert np.array_equal(scs_hyetograph(3.0, "II", 6.0, 5, window="stretch"), scs_type_ii(3.0, 6.0, 5))
