"""Segmentation's filters and peak picking (mocapdb.core.filters) against scipy.signal's, and
against known answers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mocapdb.core.filters import butter_lowpass, find_peaks, moving_average, next_fast_len, sosfiltfilt


@given(st.sampled_from([2, 4, 6, 8]), st.floats(0.001, 0.499), st.sampled_from([50.0, 100.0, 120.0, 333.0]))
def test_butter_lowpass_is_scipys_design(order, fraction, rate):
    cutoff = fraction * rate
    np.testing.assert_allclose(
        butter_lowpass(order, cutoff, rate),
        ss.butter(order, cutoff, fs=rate, output="sos"),
        rtol=1e-13,
        atol=0,
    )


@pytest.mark.parametrize(("order", "cutoff"), [(3, 5.0), (0, 5.0), (4, 0.0), (4, 50.0), (4, 80.0)])
def test_butter_lowpass_refuses_odd_orders_and_cutoffs_outside_the_band(order, cutoff):
    with pytest.raises(ValueError, match="even order"):
        butter_lowpass(order, cutoff, 100.0)


def test_a_constant_passes_unchanged_and_a_tone_loses_the_square_of_the_response():
    """Zero phase, unit gain at 0 Hz, the ends starting from their steady state: a constant
    comes out as it went in; a tone at f comes out scaled by |H(f)|² (forwards and
    backwards), |H|² = 1 / (1 + (tan(πf/fs) / tan(πfc/fs))^(2n)) for the pre-warped design."""
    rate, cutoff, n = 200.0, 5.0, 4
    sos = butter_lowpass(n, cutoff, rate)
    np.testing.assert_allclose(sosfiltfilt(sos, np.full(500, 3.25), 200), 3.25, rtol=1e-12)
    t = np.arange(4000) / rate
    for f in (1.0, 5.0, 10.0):
        y = sosfiltfilt(sos, np.sin(2 * np.pi * f * t), 200)
        h2 = 1.0 / (1.0 + (np.tan(np.pi * f / rate) / np.tan(np.pi * cutoff / rate)) ** (2 * n))
        mid = slice(1000, 3000)  # away from the ends
        np.testing.assert_allclose(y[mid], h2 * np.sin(2 * np.pi * f * t[mid]), atol=2e-3)


@settings(max_examples=80, deadline=None)
@given(
    st.integers(2, 3000),
    st.integers(1, 3),
    st.sampled_from([2, 4, 6]),
    st.floats(0.004, 0.45),
    st.floats(0.0, 1.0),
    st.integers(0, 2**32 - 1),
)
def test_sosfiltfilt_is_scipys_with_even_padding(n, channels, order, fraction, pad_share, seed):
    """Signals shorter than the filter's settling time included (a cutoff of 0.004 of the
    rate rings for thousands of samples): the convolution must not wrap around."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.normal(size=(n, channels)), axis=0) + rng.normal(size=(n, channels)) + 5.0
    sos = butter_lowpass(order, fraction * 100.0, 100.0)
    pad = int(pad_share * (n - 1))
    want = ss.sosfiltfilt(sos, x, axis=0, padtype="even", padlen=pad)
    scale = float(np.abs(want).max())
    np.testing.assert_allclose(sosfiltfilt(sos, x, pad), want, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(sosfiltfilt(sos, x[:, 0], pad), want[:, 0], rtol=0, atol=1e-12 * scale)


def test_sosfiltfilt_of_an_impulse_is_the_filters_own_response_both_ways():
    """Forwards alone (padlen 0, a signal starting at rest) the pass is the recurrence;
    forwards and backwards an impulse comes out as the impulse response's autocorrelation
    (symmetric about the impulse)."""
    sos = butter_lowpass(4, 2.0, 333.0)
    x = np.zeros(6001)
    x[3000] = 1.0
    y = sosfiltfilt(sos, x, 0)
    np.testing.assert_allclose(y, y[::-1], rtol=0, atol=1e-15)
    h = ss.sosfilt(sos, np.eye(1, 3001)[0])  # scipy's recurrence from rest
    np.testing.assert_allclose(y[3000:], np.correlate(h, h, "full")[3000:], rtol=0, atol=1e-15)


def test_sosfiltfilt_refuses_an_unstable_filter():
    sos = butter_lowpass(2, 5.0, 100.0)
    sos[0, 5] = 1.2  # |p|² = a2 > 1
    with pytest.raises(ValueError, match="not stable"):
        sosfiltfilt(sos, np.zeros(10), 0)


def test_sosfiltfilt_refuses_padding_as_long_as_the_signal():
    with pytest.raises(ValueError, match="padlen"):
        sosfiltfilt(butter_lowpass(4, 5.0, 100.0), np.zeros(10), 10)


def test_find_peaks_known_answer():
    """A plateau's peak is its middle (rounded down); a plateau at the end is no peak."""
    x = np.array([0, 1, 0, 2, 2, 0, 3, 3, 3, 1, 1, 4, 4])
    np.testing.assert_array_equal(find_peaks(x), [1, 3, 7])
    np.testing.assert_array_equal(find_peaks(x, distance=3), [3, 7])  # 1 is within 3 of the higher 3
    # prominences 1, 2, 2: 7's bases are 0 (no higher value to its left) and 1 (before the 4)
    np.testing.assert_array_equal(find_peaks(x, prominence=1.5), [3, 7])
    np.testing.assert_array_equal(find_peaks(x, prominence=2.01), [])


levels = st.integers(-4, 4).map(float)  # few levels: plateaus and ties between peaks


@settings(max_examples=300, deadline=None)
@given(
    arrays(np.float64, st.integers(0, 200), elements=levels),
    st.none() | st.integers(1, 30),
    st.none() | st.floats(0.0, 6.0),
)
def test_find_peaks_is_scipys(x, distance, prominence):
    want, _ = ss.find_peaks(x, distance=distance, prominence=prominence)
    np.testing.assert_array_equal(find_peaks(x, distance=distance, prominence=prominence), want)


def test_find_peaks_on_a_long_smooth_signal_is_scipys():
    """The segmentation's case: minima of a smoothed gyro norm, many cycles."""
    rng = np.random.default_rng(3)
    t = np.arange(60_000) / 333.0
    x = np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.sin(2 * np.pi * 2.1 * t) + 0.05 * rng.normal(size=t.size)
    x = sosfiltfilt(butter_lowpass(4, 3.0, 333.0), x, 333)
    for kw in ({}, {"distance": 300}, {"distance": 300, "prominence": 0.2}):
        np.testing.assert_array_equal(find_peaks(-x, **kw), ss.find_peaks(-x, **kw)[0])


@given(st.integers(1, 10**9))
def test_next_fast_len_is_scipys(n):
    from scipy.fft import next_fast_len as scipys

    got = next_fast_len(n)
    assert got == scipys(n, real=True)
    assert got >= n
    m = got
    for p in (2, 3, 5):
        while m % p == 0:
            m //= p
    assert m == 1  # only the factors 2, 3 and 5


def test_next_fast_len_known_answers():
    assert [next_fast_len(n) for n in (1, 7, 11, 13, 17, 97, 1000, 1025)] == [
        1,
        8,
        12,
        15,
        18,
        100,
        1000,
        1080,
    ]
    with pytest.raises(ValueError, match="at least 1"):
        next_fast_len(0)


@settings(max_examples=300)
@given(
    arrays(np.float64, st.integers(1, 300), elements=st.floats(-1e6, 1e6, allow_subnormal=False)),
    st.integers(1, 400),
)
def test_moving_average_is_scipys_bit_for_bit(x, width):
    """Widths longer than the signal included (the ends then repeat past the far end)."""
    from scipy.ndimage import uniform_filter1d

    np.testing.assert_array_equal(moving_average(x, width), uniform_filter1d(x, width, mode="nearest"))


def test_moving_average_known_answers():
    x = np.array([0.0, 0.0, 3.0, 0.0, 0.0, 6.0])
    np.testing.assert_allclose(moving_average(x, 3), [0, 1, 1, 1, 2, 4])  # the last: (0 + 6 + 6) / 3
    np.testing.assert_allclose(moving_average(x, 2), [0, 0, 1.5, 1.5, 0, 3])  # the extra sample before
    np.testing.assert_array_equal(moving_average(x, 1), x)
    assert moving_average(np.zeros(0), 5).size == 0
    with pytest.raises(ValueError, match="width"):
        moving_average(x, 0)
    with pytest.raises(ValueError, match="1-D"):
        moving_average(np.zeros((3, 2)), 2)
