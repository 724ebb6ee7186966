"""The signal-processing steps segmentation takes from scipy.signal (and scipy.fft and
scipy.ndimage), written here.

* :func:`butter_lowpass`: a digital Butterworth low-pass as second-order sections, the
  same design as ``scipy.signal.butter(order, cutoff, fs=rate, output="sos")`` (analog
  prototype, pre-warped bilinear transform, pole pairs ordered nearest the unit circle
  last, the gain in the first section).
* :func:`sosfiltfilt`: zero-phase filtering as ``scipy.signal.sosfiltfilt(sos, x, axis=0,
  padtype="even", padlen=pad)``: the signal mirrored evenly at both ends, filtered forwards
  and then backwards, each pass starting from the steady state of its first sample.
* :func:`find_peaks`: local maxima (the middle of a flat top), thinned to a minimum
  ``distance`` (higher peaks first) and kept by ``prominence``, as
  ``scipy.signal.find_peaks``.
* :func:`next_fast_len`: the smallest length of only the factors 2, 3 and 5 at least as
  long as asked, as ``scipy.fft.next_fast_len(n, real=True)`` (importing scipy.fft takes
  0.03–0.05 s beyond the scipy that segmentation loads anyway, for this one function).
* :func:`moving_average`: the centred moving average of ``scipy.ndimage.uniform_filter1d(x,
  width, mode="nearest")``, bit for bit (importing scipy.ndimage takes 0.09–0.14 s beyond
  scipy.linalg, for this one function).

Why by hand: importing scipy.signal takes 0.32 s on our 2-core machine (it loads
scipy.stats and rewrites several hundred docstrings on import), a fifth of a 60-s
reconstruction from the command line, for three functions (``benchmarks/cli_startup.py``);
with these, a reconstruction imports no scipy at all (scipy.linalg alone is 0.15–0.2 s).
Each function here is tested against scipy's (``tests/test_filters.py``). A pass of the
filter is the recurrence of its sections, ``y[n] = b·(x[n], x[n−1], x[n−2]) − a₁y[n−1] −
a₂y[n−2]``, a linear map of the signal: it is applied as what it is, a convolution with the
cascade's impulse response, by numpy's FFT (the response multiplied in the frequency
domain over enough samples that the impulse response has died away, by e^−50, before it
could wrap around), not a Python loop over samples. Within 1.3·10⁻¹³ of scipy's
recurrence (relative to the signal), as close as that recurrence solved by LAPACK was.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["butter_lowpass", "find_peaks", "moving_average", "next_fast_len", "sosfiltfilt"]

Array = NDArray[np.float64]


def butter_lowpass(order: int, cutoff: float, rate: float) -> Array:
    """Second-order sections (order/2, 6) ``[b0, b1, b2, 1, a1, a2]`` of a digital
    Butterworth low-pass of even ``order`` with −3 dB at ``cutoff`` Hz for samples at
    ``rate`` Hz (``0 < cutoff < rate / 2``); unit gain at 0 Hz."""
    if order < 2 or order % 2 or not 0.0 < cutoff < rate / 2:
        raise ValueError(f"need an even order ≥ 2 and 0 < cutoff < rate/2; got {order}, {cutoff}, {rate} Hz")
    # analog prototype poles on the left half of the unit circle, moved to the pre-warped
    # cutoff; the bilinear transform (sample rate 2 after normalising to Nyquist, as scipy)
    # maps them into the unit disc and puts every zero at z = −1
    warped = 4.0 * math.tan(math.pi * (2.0 * cutoff / rate) / 2.0)
    p = warped * -np.exp(1j * np.pi * np.arange(-order + 1, order, 2) / (2 * order))
    pz = (4.0 + p) / (4.0 - p)
    gain = warped**order * float(np.real(1.0 / np.prod(4.0 - p)))
    # one section per conjugate pair, z² + a1 z + a2 = (z − q)(z − q̄) over two zeros at −1;
    # the pair nearest the unit circle last
    upper = sorted(pz[np.imag(pz) > 0], key=abs)
    sos = np.array([(1.0, 2.0, 1.0, 1.0, -2.0 * q.real, (q * np.conj(q)).real) for q in upper])
    sos[0, :3] *= gain
    return sos


#: A pass's impulse response is cut where it has fallen by e^−50 (2·10⁻²²) from its start.
_DECAY = 50.0


def _settling(sos: Array) -> int:
    """Samples after which the impulse response of every section of ``sos`` has fallen by
    e^−:data:`_DECAY`: its slowest pole's radius ``r`` raised to that power."""
    r = 0.0
    for a1, a2 in sos[:, 4:6]:
        disc = a1 * a1 - 4.0 * a2
        if disc < 0:  # a complex pair: |p|² = a2
            r = max(r, math.sqrt(a2))
        else:
            r = max(r, abs(-a1 + math.copysign(math.sqrt(disc), -a1)) / 2.0)
    if not r < 1.0:
        raise ValueError(f"the filter is not stable (a pole of radius {r:.6g})")
    return 1 if r == 0.0 else math.ceil(_DECAY / -math.log(r))


def _response(sos: Array, length: int) -> NDArray[np.complex128]:
    """The cascade's frequency response ``∏ b(z)/a(z)``, ``z = e^(−iω)``, at the
    ``length // 2 + 1`` frequencies of a real FFT of ``length`` samples."""
    z = np.exp(-2j * np.pi * np.arange(length // 2 + 1) / length)
    h = np.ones(z.size, dtype=np.complex128)
    for b0, b1, b2, a0, a1, a2 in sos:
        h *= (b0 + z * (b1 + z * b2)) / (a0 + z * (a1 + z * a2))
    return h


def _causal(response: NDArray[np.complex128], length: int, gain: float, x: Array) -> Array:
    """The cascade over ``x`` (N, C) forwards, started in the steady state of the first
    sample (scipy's ``sosfilt`` with ``zi = sosfilt_zi(sos) · x[0]``): that state's
    constant output ``gain · x[0]`` plus the response to ``x − x[0]`` from rest, a
    convolution with the impulse response (``response`` over ``length ≥ N`` plus its
    settling time, so nothing wraps around)."""
    first = x[0]
    spectrum = np.fft.rfft(x - first, length, axis=0) * response[:, None]
    return gain * first + np.fft.irfft(spectrum, length, axis=0)[: x.shape[0]]


def sosfiltfilt(sos: Array, x: ArrayLike, padlen: int, odd: bool = False) -> Array:
    """Zero-phase filtering of ``x`` (N,) or (N, C) along its first axis by second-order
    sections ``sos`` (S, 6): ``padlen`` samples mirrored onto each end (``0 ≤ padlen <
    N``; evenly, or with ``odd`` through the end sample, which keeps the end's slope, as
    scipy's default does), filtered forwards, then backwards, the padding cut off again."""
    x = np.asarray(x, dtype=np.float64)
    flat = x.ndim == 1
    y = x[:, None] if flat else x.reshape(x.shape[0], -1)
    if not 0 <= padlen < y.shape[0]:
        raise ValueError(f"padlen must be in [0, {y.shape[0]}), got {padlen}")
    if padlen and odd:
        y = np.concatenate([2 * y[:1] - y[padlen:0:-1], y, 2 * y[-1:] - y[-2 : -padlen - 2 : -1]])
    elif padlen:
        y = np.concatenate([y[padlen:0:-1], y, y[-2 : -padlen - 2 : -1]])
    length = next_fast_len(y.shape[0] + _settling(sos))
    response = _response(sos, length)
    gain = math.prod(float(s[:3].sum() / s[3:].sum()) for s in sos)  # at 0 Hz
    y = _causal(response, length, gain, y)
    y = _causal(response, length, gain, y[::-1])[::-1]
    y = y[padlen : y.shape[0] - padlen]
    return np.ascontiguousarray(y[:, 0] if flat else y.reshape(x.shape))


def moving_average(x: ArrayLike, width: int) -> Array:
    """The mean of ``x`` (N,) over ``width`` samples centred on each sample (the extra one
    of an even width before it), the ends extended by repeating the first and last
    values; the same numbers as ``scipy.ndimage.uniform_filter1d(x, width,
    mode="nearest")``, which keeps a running sum: the first window's sum, then each step
    adds the sample entering and subtracts the one leaving (in that order, sequentially:
    ``np.cumsum`` accumulates left to right), divided by ``width`` at every sample."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or width < 1:
        raise ValueError(f"need a 1-D signal and a width ≥ 1; got shape {x.shape}, width {width}")
    if x.size == 0:
        return x.copy()
    before = width // 2
    padded = np.concatenate([np.full(before, x[0]), x, np.full(width - before - 1, x[-1])])
    first = np.cumsum(padded[:width])[-1]
    steps = padded[width:] - padded[: x.size - 1]  # entering minus leaving, per step
    return np.cumsum(np.concatenate([[first], steps])) / width


def _local_maxima(x: Array) -> NDArray[np.int64]:
    """Indices of the local maxima of ``x`` (N,): the middle (rounded down) of each run of
    equal values with a lower value on both sides; the two ends are never maxima."""
    change = np.flatnonzero(np.diff(x) != 0)  # x[k] != x[k + 1]
    up = x[change + 1] > x[change]
    top = up[:-1] & ~up[1:]  # a rise into a run, then a fall out of it
    left, right = change[:-1][top] + 1, change[1:][top]
    return (left + right) // 2


def _thinned(peaks: NDArray[np.int64], height: Array, distance: float) -> NDArray[np.bool_]:
    """Which ``peaks`` (sorted) to keep so that no two are closer than ``distance``
    samples: the highest first, each removing the lower ones near it (scipy's order,
    ties included)."""
    distance = math.ceil(distance)
    keep = np.ones(peaks.size, dtype=bool)
    # a loop over peaks, not samples: each removes its neighbours within ``distance``
    for j in np.argsort(height)[::-1].tolist():
        if not keep[j]:
            continue
        lo = np.searchsorted(peaks, peaks[j] - distance, side="right")
        hi = np.searchsorted(peaks, peaks[j] + distance, side="left")
        keep[lo:j] = False
        keep[j + 1 : hi] = False
    return keep


def _lowest_before_higher(run: Array, top: float) -> float:
    """The lowest value of ``run`` (which starts at a peak of height ``top``) before its
    first value above ``top``: the base on that side of the peak."""
    width = 1024
    while True:  # look a cycle or two away first: the higher value is usually near
        seen = run[:width]
        above = np.flatnonzero(seen > top)
        if above.size:
            return float(seen[: above[0]].min())
        if width >= run.size:
            return float(seen.min())
        width *= 4


def _prominences(x: Array, peaks: NDArray[np.int64]) -> Array:
    """How far each peak rises above the higher of its two bases (the lowest points
    between it and the nearest higher value on each side, or the signal's end)."""
    out = np.empty(peaks.size)
    for i, p in enumerate(peaks.tolist()):  # a loop over peaks, each search vectorised
        top = float(x[p])
        out[i] = top - max(_lowest_before_higher(x[p::-1], top), _lowest_before_higher(x[p:], top))
    return out


def find_peaks(
    x: ArrayLike, distance: float | None = None, prominence: float | None = None
) -> NDArray[np.int64]:
    """Indices of the peaks of ``x`` (N,): local maxima, then (with ``distance`` ≥ 1)
    thinned so none are closer than ``distance`` samples, then (with ``prominence``) those
    rising at least that far above their bases."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"find_peaks takes a 1-D signal, got shape {x.shape}")
    peaks = _local_maxima(x) if x.size >= 3 else np.zeros(0, dtype=np.int64)
    if distance is not None:
        if distance < 1:
            raise ValueError(f"distance must be at least 1 sample, got {distance}")
        peaks = peaks[_thinned(peaks, x[peaks], distance)]
    if prominence is not None:
        peaks = peaks[_prominences(x, peaks) >= prominence]
    return peaks


def next_fast_len(n: int) -> int:
    """The smallest ``2^a · 3^b · 5^c ≥ n`` (``n ≥ 1``): a length at which a real FFT
    (numpy's pocketfft) runs fast."""
    if n < 1:
        raise ValueError(f"need a length of at least 1, got {n}")
    best = 1 << (n - 1).bit_length()  # the next power of two
    f5 = 1
    while f5 < best:  # over 5^c, then 3^b, each topped up by the least power of two
        f35 = f5
        while f35 < best:
            need = -(-n // f35)  # ⌈n / f35⌉
            best = min(best, f35 << (need - 1).bit_length())
            f35 *= 3
        f5 *= 5
    return best
