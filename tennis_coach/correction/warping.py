"""The stroke window's time grid and the alignment of a stroke to a template on it.

A stroke window is the stroke's channels resampled on `GRID_S`: `BEFORE_S` before to `AFTER_S`
after contact, at `RATE_HZ` (normalised time `TIME_NORM`: -1 start, 0 contact, 1 end). `align`
warps a series onto a template by dynamic time warping (dtaidistance), before and after contact
separately so that contact stays on contact; `warp` and `inverse` read values through a mapping;
`phase_spans` turns phase start times into grid samples.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from tennis_coach.segment import PHASES

RATE_HZ = 30.0
BEFORE_S = 1.0
AFTER_S = 0.6
GRID_S = np.arange(-round(BEFORE_S * RATE_HZ), round(AFTER_S * RATE_HZ) + 1) / RATE_HZ
CONTACT_INDEX = int(np.flatnonzero(GRID_S == 0)[0])
TIME_NORM = np.where(GRID_S < 0, GRID_S / BEFORE_S, GRID_S / AFTER_S)  # -1 start, 0 contact, 1 end
DTW_BAND = 6  # samples (0.2 s): how far warping may move a sample
CONTACT_HALF_WIDTH = 1  # samples either side of contact that make the `contact` phase


def phase_spans(starts_s: dict[str, float]) -> dict[str, tuple[int, int]]:
    """[start, stop) grid samples of each phase from phase start times (s from contact).

    The `contact` phase is the contact sample and `CONTACT_HALF_WIDTH` either side; phases
    outside the grid, or squeezed to nothing, are left out.
    """
    n = len(GRID_S)
    c, w = CONTACT_INDEX, CONTACT_HALF_WIDTH
    index = {name: int(np.clip(round(CONTACT_INDEX + s * RATE_HZ), 0, n))
             for name, s in starts_s.items()}
    bounds = {"ready": (index.get("ready", 0), index.get("backswing", 0)),
              "backswing": (index.get("backswing", 0), index.get("forward_swing", c - w)),
              "forward_swing": (index.get("forward_swing", c - w), c - w),
              "contact": (c - w, c + w + 1), "follow_through": (c + w + 1, n)}
    spans = {}
    for name in PHASES:
        start, stop = bounds[name]
        start, stop = max(0, start), min(n, stop)
        if name == "backswing":
            stop = min(stop, c - w)
        if stop - start >= 1:
            spans[name] = (start, stop)
    return spans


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
