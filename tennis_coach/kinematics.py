"""Kinematics stage: clean a skeleton sequence, then 2D joint and segment angles and velocities.

Cleaning, in this order (Sports2D's practice, plus a left/right repair):
0. left/right swaps are repaired (`repair_swaps`): pose models sometimes label the whole body's
   sides the other way round for a few frames (a player turning his back); the labelling of each
   frame, as given or swapped, is chosen by dynamic programming so that the joints move least
   from frame to frame, with a small cost for every swapped frame;
then per joint coordinate:
1. keypoints below `min_confidence` are treated as missing;
2. outliers are rejected with a Hampel identifier (a sample further than `hampel_sigma` robust
   standard deviations and `hampel_min_jump` torso lengths from the median of its
   `hampel_window` neighbours becomes missing);
3. gaps of at most `max_gap_frames` are filled by linear interpolation; longer gaps stay NaN and
   are reported in `CleaningReport.long_gaps`;
4. a zero-phase Butterworth low-pass (`filter_order`, `cutoff_hz`; scipy's `filtfilt`) on each
   run of valid samples long enough for it.

Angles (degrees; image y points down, angles are computed with y up). Joint angles are 0 when
the limb is straight, as in Sports2D:
- `<side>_elbow_deg`: 180 - angle(wrist, elbow, shoulder); 0 = arm straight, 90 = right angle.
- `<side>_knee_deg`: 180 - angle(ankle, knee, hip); 0 = leg straight.
- `<side>_wrist_deg`: 180 - angle(index finger, wrist, elbow); 0 = hand in line with forearm.
- `<side>_shoulder_deg`: angle between the upper arm (shoulder -> elbow) and the trunk pointing
  down (neck -> pelvis); 0 = arm hanging along the trunk, 90 = arm horizontal, 180 = arm up.
- `<side>_hip_deg`: angle between the thigh (hip -> knee) and the trunk pointing down; 0 = thigh
  in line with the trunk, larger = more hip flexion (or extension: 2D angles carry no sign here).
- `<side>_ankle_deg`: angle between the shank (knee -> ankle) and the foot (heel -> toe) minus
  90; 0 = foot perpendicular to the shank.
Segment angles are signed, counter-clockwise from the image's vertical or horizontal:
- `trunk_inclination_deg`: pelvis -> neck from the vertical; positive = leaning to image right;
  unwrapped over time so it never jumps by 360 deg.
- `shoulder_line_deg`, `hip_line_deg`: inclination of the shoulder (hip) line from the
  horizontal, positive = rising to image right, in (-90, 90). A line has no direction, so the
  value does not depend on which shoulder is which (a pose model swapping left and right does not
  change it), nor on the clip's history: the same stance reads the same in every clip. Where the
  line is shorter than `MIN_LINE_TORSO` torso lengths (the player side-on to the camera) its
  inclination is not measurable and is NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import pandas as pd
from scipy.ndimage import maximum_filter, median_filter

from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import JOINT_INDEX, MIRROR_PAIRS, add_derived_joints

SIDES = ("right", "left")
HAMPEL_PASSES = 3
LEFT_HANDED_SPEED_RATIO = 1.25
SWAP_COST_TORSO = 0.3  # per swapped frame, in torso lengths of mean joint travel
MIN_LINE_TORSO = 0.15  # shoulder or hip lines shorter than this (torso lengths) have no angle
# The fewest frames each stage works on (fewer: the stage leaves the sequence as it is, or gives
# NaN for what it cannot measure); the Butterworth's need depends on its order
# (`lowpass_min_frames`), the Hampel identifier's on its window (`KinematicsConfig`).
MIN_GRADIENT_FRAMES = 2  # a finite-difference derivative (velocities, speeds)
MIN_SWAP_FRAMES = 3  # a left/right swap is told from the motion before and after it


@dataclass(frozen=True)
class KinematicsConfig:
    """Cleaning and filtering parameters (defaults follow Sports2D)."""

    min_confidence: float = 0.3
    hampel_window: int = 7
    hampel_sigma: float = 3.0
    hampel_min_jump: float = 0.25  # an outlier is also this many torso lengths off the median
    max_gap_frames: int = 10
    cutoff_hz: float = 6.0
    filter_order: int = 4


@dataclass(frozen=True)
class CleaningReport:
    """What cleaning did: outliers removed, gaps filled, and gaps too long to fill."""

    n_outliers: int = 0
    n_filled: int = 0
    long_gaps: list[tuple[str, int, int]] = field(default_factory=list)  # (joint, start, stop)
    filtered: bool = False
    n_swapped: int = 0  # frames whose left and right labels were swapped back

    def summary(self) -> str:
        text = f"{self.n_outliers} outliers rejected, {self.n_filled} samples interpolated"
        if self.n_swapped:
            text += f", left/right repaired in {self.n_swapped} frames"
        if self.long_gaps:
            text += f", {len(self.long_gaps)} gaps too long to fill"
        return text + ("" if self.filtered else ", not low-pass filtered (too short)")


def clean(sequence: SkeletonSequence, config: KinematicsConfig = KinematicsConfig()
          ) -> tuple[SkeletonSequence, CleaningReport]:
    """Repair left/right swaps, reject outliers, fill short gaps, low-pass every joint (the 3D
    joints, `world_xyz`, get the swap repair only).

    A variable-frame-rate sequence is cleaned on a regular grid (`SkeletonSequence.uniform`)
    and sampled back at its own frames' times, so it keeps one row per decoded frame."""
    if sequence.variable_rate:
        regular, report = clean(sequence.uniform(), config)
        world = (None if sequence.world_xyz is None
                 else repair_swaps(sequence, config.min_confidence)[0].world_xyz)
        return sequence.replace(points=add_derived_joints(
            regular.resampled_points(sequence.time_s)), world_xyz=world), report
    sequence, n_swapped = repair_swaps(sequence, config.min_confidence)
    points = sequence.points.copy()
    missing = ~(points[..., 2] >= config.min_confidence) | ~np.isfinite(points[..., :2]).all(-1)
    points[missing, :2] = np.nan
    n_outliers = n_filled = 0
    long_gaps: list[tuple[str, int, int]] = []
    filtered = False
    min_jump = config.hampel_min_jump * np.nan_to_num(sequence.torso_length(), nan=0.0)
    for j, name in enumerate(sequence.joint_names):
        for axis in (0, 1):
            track, outliers = hampel(points[:, j, axis], config.hampel_window,
                                     config.hampel_sigma, min_jump)
            n_outliers += int(outliers.sum())
            track, filled, gaps = fill_gaps(track, config.max_gap_frames)
            n_filled += int(filled.sum())
            if axis == 0:
                long_gaps += [(name, int(start), int(stop)) for start, stop in gaps]
            track, did_filter = lowpass(track, sequence.fps, config.cutoff_hz, config.filter_order)
            filtered |= did_filter
            points[:, j, axis] = track
    points[..., 2] = np.where(np.isfinite(points[..., 0]), np.maximum(points[..., 2], 0), 0)
    points = add_derived_joints(points)  # neck and pelvis stay the midpoints of what was cleaned
    report = CleaningReport(n_outliers, n_filled // 2, long_gaps, filtered, n_swapped)
    return sequence.replace(points=points), report


def repair_swaps(sequence: SkeletonSequence, min_confidence: float = 0.3,
                 swap_cost: float = SWAP_COST_TORSO) -> tuple[SkeletonSequence, int]:
    """Undo whole-body left/right label swaps; returns the sequence and how many frames changed.

    Two states per frame (labels as given, or swapped). Moving from one frame to the next costs
    the mean distance the confident left/right joints travel under the two frames' states, in
    torso lengths;
    a swapped frame costs `swap_cost` more. The cheapest path (Viterbi) gives each frame's state.
    """
    n = sequence.n_frames
    if n < MIN_SWAP_FRAMES:
        return sequence, 0
    order = [sequence.joint_names.index(MIRROR_PAIRS[name]) for name in sequence.joint_names]
    sided = [j for j, k in enumerate(order) if j != k]  # joints that have a left/right twin
    xy = np.where((sequence.confidence >= min_confidence)[..., None], sequence.xy, np.nan)
    views = np.stack([xy[:, sided], xy[:, order][:, sided]])  # (state, T, sided joints, 2)
    scale = sequence.torso_length()
    scale = scale if np.isfinite(scale) and scale > 0 else 1.0
    step = np.empty((n - 1, 2, 2))  # step[t, a, b]: frame t in state a -> frame t + 1 in state b
    for a in (0, 1):
        for b in (0, 1):
            distance = np.linalg.norm(views[b, 1:] - views[a, :-1], axis=2) / scale
            known = np.isfinite(distance)
            step[:, a, b] = np.where(known, distance, 0.0).sum(1) / np.maximum(known.sum(1), 1)
    total = np.array([0.0, swap_cost])
    back = np.zeros((n, 2), dtype=int)
    for t in range(n - 1):
        candidates = total[:, None] + step[t]  # (from, to)
        back[t + 1] = np.argmin(candidates, axis=0)
        total = candidates.min(axis=0) + np.array([0.0, swap_cost])
    states = np.empty(n, dtype=int)
    states[-1] = int(np.argmin(total))
    for t in range(n - 1, 0, -1):
        states[t - 1] = back[t, states[t]]
    swapped = states == 1
    if not swapped.any():
        return sequence, 0
    points = sequence.points.copy()
    points[swapped] = points[swapped][:, order]
    world = None if sequence.world_xyz is None else sequence.world_xyz.copy()
    if world is not None:
        world[swapped] = world[swapped][:, order]
    return (sequence.replace(points=add_derived_joints(points), world_xyz=world),
            int(swapped.sum()))


def hampel(track: np.ndarray, window: int, n_sigma: float, min_jump: float = 0.0
           ) -> tuple[np.ndarray, np.ndarray]:
    """Hampel identifier: mark samples far from their moving median as missing (NaN).

    A sample is an outlier when its residual from the `window`-sample moving median exceeds
    both `n_sigma` robust standard deviations of the residuals (1.4826 x their median absolute
    value over the whole track: a local MAD is inflated by the spike itself on a fast limb) and
    `min_jump`, which keeps the peaks of a smooth fast motion from being clipped. Each pass
    flags only the worst sample of a neighbourhood; up to `HAMPEL_PASSES` passes. The flagged
    samples come back as NaN so that gap filling interpolates them from their neighbours
    (better than the median on a fast limb). A track with fewer than `window` valid samples
    is left as it is. Returns the track and the outlier mask.
    """
    valid = np.isfinite(track)
    outliers = np.zeros(track.shape, dtype=bool)
    if valid.sum() < window:
        return track.copy(), outliers
    values = track[valid]
    flagged = np.zeros(values.shape, dtype=bool)
    for _ in range(HAMPEL_PASSES):
        median = median_filter(values, size=window, mode="nearest")
        residual = np.abs(values - median)
        sigma = 1.4826 * np.median(residual)
        # only the worst sample of a neighbourhood: a spike shifts its neighbours' medians too
        worst = residual >= maximum_filter(residual, size=window, mode="nearest")
        is_outlier = worst & (residual > max(n_sigma * sigma, min_jump, 1e-9))
        if not is_outlier.any():
            break
        values = np.where(is_outlier, median, values)
        flagged |= is_outlier
    outliers[np.flatnonzero(valid)[flagged]] = True
    out = track.copy()
    out[outliers] = np.nan
    return out, outliers


def fill_gaps(track: np.ndarray, max_gap: int
              ) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """Linear interpolation over interior gaps of at most `max_gap` samples.

    Returns the track, a mask of filled samples, and the (start, stop) of gaps left unfilled
    (interior gaps that were too long, and missing samples at either end; none for a track
    without any valid sample).
    """
    out = track.copy()
    filled = np.zeros(track.shape, dtype=bool)
    valid_idx = np.flatnonzero(np.isfinite(track))
    unfilled: list[tuple[int, int]] = []
    if valid_idx.size == 0:  # a joint the source does not have: nothing to fill or report
        return out, filled, []
    for start, stop in _nan_runs(track):
        interior = start > 0 and stop < len(track)
        if interior and stop - start <= max_gap:
            out[start:stop] = np.interp(np.arange(start, stop), valid_idx, track[valid_idx])
            filled[start:stop] = True
        else:
            unfilled.append((start, stop))
    return out, filled, unfilled


@lru_cache(maxsize=64)
def butterworth(order: int, normalised_cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """The low-pass's (b, a) coefficients, designed once per order and cutoff (a design costs
    about 1 ms, and `clean` filters every coordinate of every joint)."""
    from scipy.signal import butter

    return butter(order, normalised_cutoff)


def lowpass_min_frames(order: int) -> int:
    """The fewest samples a run needs for `lowpass`: more than filtfilt's padding, 3 x the
    Butterworth's order + 1 coefficients."""
    return 3 * (order + 1) + 1


def lowpass(track: np.ndarray, fps: float, cutoff_hz: float, order: int
            ) -> tuple[np.ndarray, bool]:
    """Zero-phase Butterworth on each valid run of at least `lowpass_min_frames(order)`
    samples (shorter runs are left as they are); returns (track, ran)."""
    if cutoff_hz <= 0 or cutoff_hz >= fps / 2:
        return track, False
    # imported here: scipy.signal takes about 0.5 s to import, which `pipeline` does in the
    # background while the pose model runs (`warm_imports`)
    from scipy.signal import filtfilt

    b, a = butterworth(order, cutoff_hz / (fps / 2))
    min_length = lowpass_min_frames(order)
    out = track.copy()
    ran = False
    for start, stop in _valid_runs(track):
        if stop - start >= min_length:
            out[start:stop] = filtfilt(b, a, track[start:stop])
            ran = True
    return out, ran


def _nan_runs(track: np.ndarray) -> list[tuple[int, int]]:
    return _runs(~np.isfinite(track))


def _valid_runs(track: np.ndarray) -> list[tuple[int, int]]:
    return _runs(np.isfinite(track))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True values."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


# ----- angles ----------------------------------------------------------------------------------
def _vec(xy: np.ndarray, a: str, b: str) -> np.ndarray:
    """(T, 2) vector from joint a to joint b, with y pointing up."""
    v = xy[:, JOINT_INDEX[b]] - xy[:, JOINT_INDEX[a]]
    return v * np.array([1.0, -1.0])


def _between_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unsigned angle between two vector series, 0..180 deg."""
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    dot = (u * v).sum(axis=1)
    return np.degrees(np.abs(np.arctan2(cross, dot)))


def _line_inclination_deg(v: np.ndarray, torso: np.ndarray) -> np.ndarray:
    """Inclination of the lines along a vector series, in (-90, 90) deg; NaN where too short."""
    with np.errstate(divide="ignore", invalid="ignore"):
        angle = np.degrees(np.arctan(v[:, 1] / v[:, 0]))
    too_short = ~(np.linalg.norm(v, axis=1) >= MIN_LINE_TORSO * torso)
    return np.where(too_short, np.nan, angle)


def _unwrapped_deg(angle_rad: np.ndarray) -> np.ndarray:
    """Degrees, unwrapped over the valid samples so they never jump by 360."""
    out = angle_rad.copy()
    valid = np.isfinite(out)
    out[valid] = np.unwrap(out[valid])
    return np.degrees(out)


def joint_angles(sequence: SkeletonSequence) -> pd.DataFrame:
    """All angles of the module docstring, one column each, with `time_s`; NaN where unknown."""
    xy = sequence.xy
    trunk_down = _vec(xy, "neck", "pelvis")
    columns: dict[str, np.ndarray] = {"time_s": sequence.time_s}
    for side in SIDES:
        def seg(a: str, b: str) -> np.ndarray:
            return _vec(xy, f"{side}_{a}", f"{side}_{b}")
        columns[f"{side}_elbow_deg"] = 180 - _between_deg(seg("elbow", "wrist"), seg("elbow", "shoulder"))
        columns[f"{side}_knee_deg"] = 180 - _between_deg(seg("knee", "ankle"), seg("knee", "hip"))
        columns[f"{side}_wrist_deg"] = 180 - _between_deg(seg("wrist", "index"), seg("wrist", "elbow"))
        columns[f"{side}_shoulder_deg"] = _between_deg(seg("shoulder", "elbow"), trunk_down)
        columns[f"{side}_hip_deg"] = _between_deg(seg("hip", "knee"), trunk_down)
        columns[f"{side}_ankle_deg"] = _between_deg(seg("knee", "ankle"), seg("heel", "foot_index")) - 90
    trunk_up = -trunk_down
    columns["trunk_inclination_deg"] = _unwrapped_deg(np.arctan2(trunk_up[:, 0], trunk_up[:, 1]))
    torso = np.linalg.norm(trunk_down, axis=1)
    columns["shoulder_line_deg"] = _line_inclination_deg(
        _vec(xy, "left_shoulder", "right_shoulder"), torso)
    columns["hip_line_deg"] = _line_inclination_deg(_vec(xy, "left_hip", "right_hip"), torso)
    return pd.DataFrame(columns)


def angular_velocities(angles: pd.DataFrame) -> pd.DataFrame:
    """d(angle)/dt in deg/s for every `*_deg` column (columns renamed `*_deg_per_s`), against the
    `time_s` column (so a variable-frame-rate clip's own frame times); NaN (unknown) with fewer
    than `MIN_GRADIENT_FRAMES` frames."""
    time_s = angles["time_s"].to_numpy(float)
    out = {"time_s": time_s}
    for column in angles.columns:
        if column.endswith("_deg"):
            values = angles[column].to_numpy(float)
            out[column.replace("_deg", "_deg_per_s")] = (
                np.gradient(values, time_s) if len(values) >= MIN_GRADIENT_FRAMES
                else np.full_like(values, np.nan))
    return pd.DataFrame(out)


# ----- handedness ------------------------------------------------------------------------------
def wrist_speeds(sequence: SkeletonSequence) -> dict[str, np.ndarray]:
    """Per side, (T,) wrist speed relative to the pelvis, in torso lengths per second; NaN
    (unknown) with fewer than `MIN_GRADIENT_FRAMES` frames."""
    scale = sequence.torso_length()
    pelvis = sequence.joint_xy("pelvis")
    speeds = {}
    for side in SIDES:
        rel = (sequence.joint_xy(f"{side}_wrist") - pelvis) / scale
        speeds[side] = (np.linalg.norm(np.gradient(rel, 1.0 / sequence.fps, axis=0), axis=1)
                        if sequence.n_frames >= MIN_GRADIENT_FRAMES
                        else np.full(sequence.n_frames, np.nan))
    return speeds


def detect_handedness(sequence: SkeletonSequence, left_ratio: float = LEFT_HANDED_SPEED_RATIO
                      ) -> str:
    """'right' or 'left' from the wrists' speeds relative to the body (95th percentile).

    Most players are right-handed, so 'left' needs the left wrist to be clearly faster
    (`left_ratio` times). A right-hander's two-handed backhand drives the left arm hard and can
    still read as 'left': give the handedness when it is known.
    """
    speeds = wrist_speeds(sequence)
    peak = {side: np.nanpercentile(s, 95) if np.isfinite(s).any() else 0.0
            for side, s in speeds.items()}
    return "left" if peak["left"] > left_ratio * peak["right"] else "right"


def mirror(sequence: SkeletonSequence) -> SkeletonSequence:
    """Mirror left-right: flip x about the image centre (3D joints: about the hips' plane) and
    swap left/right joint names."""
    width = float(sequence.image_size[0]) if sequence.image_size else 1.0
    order = [sequence.joint_names.index(MIRROR_PAIRS.get(n, n)) for n in sequence.joint_names]
    points = sequence.points[:, order].copy()
    points[..., 0] = width - points[..., 0]
    world = None if sequence.world_xyz is None else sequence.world_xyz[:, order].copy()
    if world is not None:
        world[..., 0] = -world[..., 0]
    return sequence.replace(points=add_derived_joints(points), world_xyz=world)


def to_right_handed(sequence: SkeletonSequence, handedness: str = "auto"
                    ) -> tuple[SkeletonSequence, str]:
    """Mirror a left-handed player so the hitting arm is always `right_*`; returns the side used."""
    side = detect_handedness(sequence) if handedness == "auto" else handedness
    if side not in SIDES:
        raise ValueError(f"handedness must be 'auto', 'right' or 'left', got {handedness!r}")
    return (mirror(sequence) if side == "left" else sequence), side
