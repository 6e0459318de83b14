"""The references' time grid around contact, and dynamic time warping of a stroke onto a
template on it (`align`, `warp`, `inverse`), before and after contact separately so that contact
stays on contact."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

RATE_HZ = 30.0
BEFORE_S = 1.0
AFTER_S = 0.6
GRID_S = np.arange(-round(BEFORE_S * RATE_HZ), round(AFTER_S * RATE_HZ) + 1) / RATE_HZ
CONTACT_INDEX = int(np.flatnonzero(GRID_S == 0)[0])
TIME_NORM = np.where(GRID_S < 0, GRID_S / BEFORE_S, GRID_S / AFTER_S)  # -1 start, 0 contact, 1 end
DTW_BAND = 6  # samples (0.2 s): how far warping may move a sample


def align(template_deg: np.ndarray, series_deg: np.ndarray, scale_deg: np.ndarray,
          band: int = DTW_BAND) -> np.ndarray:
    """(N,) fractional series sample matched to each template sample, contact on contact.

    Dynamic time warping (dtaidistance, Sakoe-Chiba band `band`) on the channels divided by
    `scale_deg`, separately before and after contact; the path is averaged per template sample,
    smoothed and kept non-decreasing. Unknown samples are filled from neighbours (or the
    template) for the matching only.
    """
    from dtaidistance import dtw_ndim

    template = fill_unknown(template_deg, np.zeros_like(template_deg)) / scale_deg
    series = fill_unknown(series_deg, template_deg) / scale_deg
    mapping = np.empty(len(template))
    for lo, hi in ((0, CONTACT_INDEX + 1), (CONTACT_INDEX, len(template))):
        a = np.ascontiguousarray(template[lo:hi], dtype=np.double)
        b = np.ascontiguousarray(series[lo:hi], dtype=np.double)
        path = dtw_ndim.warping_path(a, b, window=band, use_c=True)
        matched = np.zeros(hi - lo)
        counts = np.zeros(hi - lo)
        for i, j in path:
            matched[i] += j
            counts[i] += 1
        half = matched / np.maximum(counts, 1)
        half = gaussian_filter1d(half, 1.0, mode="nearest")
        half = np.maximum.accumulate(np.clip(half, 0, hi - lo - 1))
        half[0], half[-1] = 0.0, hi - lo - 1.0  # the window's ends and contact stay put
        mapping[lo:hi] = lo + half
    return np.maximum.accumulate(mapping)


def warp(values: np.ndarray, mapping: np.ndarray) -> np.ndarray:
    """(N, C) values read at the fractional samples of `mapping` (NaN stays NaN)."""
    samples = np.arange(len(values))
    return np.column_stack([interp_valid(mapping, samples, values[:, c])
                            for c in range(values.shape[1])])


def inverse(mapping: np.ndarray) -> np.ndarray:
    """The template sample matched to each series sample (mapping is non-decreasing)."""
    n = len(mapping)
    strictly = mapping + np.arange(n) * 1e-6
    return np.interp(np.arange(n), strictly, np.arange(n, dtype=float))


def fill_unknown(values: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unknown samples interpolated along time; a channel with no sample takes the fallback."""
    out = values.copy()
    samples = np.arange(len(values))
    for c in range(values.shape[1]):
        known = np.isfinite(out[:, c])
        if known.any():
            out[:, c] = np.interp(samples, samples[known], out[known, c])
        else:
            out[:, c] = np.nan_to_num(fallback[:, c], nan=0.0)
    return np.nan_to_num(out, nan=0.0)


def interp_valid(positions: np.ndarray, frames: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation at fractional frame positions; NaN next to unknown or outside."""
    out = np.full(len(positions), np.nan)
    inside = (positions >= 0) & (positions <= len(values) - 1)
    lo = np.floor(np.clip(positions, 0, len(values) - 1)).astype(int)
    hi = np.minimum(lo + 1, len(values) - 1)
    weight = np.clip(positions, 0, len(values) - 1) - lo
    both = inside & np.isfinite(values[lo]) & np.isfinite(values[hi])
    out[both] = ((1 - weight) * values[lo] + weight * values[hi])[both]
    return out
