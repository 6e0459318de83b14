"""The canonical skeleton every pose source maps onto, and the paper's skeleton node model.

Joints: the 17 COCO body keypoints, then the extra BlazePose points useful for tennis (heels, toes,
index fingers), then two derived joints, `neck` (mid-shoulders) and `pelvis` (mid-hips), that
make the paper's connection points explicit. A source that lacks a joint leaves it NaN.

Node model (paper section 2): on the 15-node body graph (head = nose, neck, shoulders, elbows,
wrists, pelvis, hips, knees, ankles) a node with one link is an *end point* (head, hands, feet),
with two links an *ordinary point*, with three or more a *connection point* (neck, pelvis).
"""

from __future__ import annotations

from enum import Enum

import numpy as np

COCO17_JOINTS: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)
EXTRA_JOINTS: tuple[str, ...] = (
    "left_heel", "right_heel", "left_foot_index", "right_foot_index", "left_index", "right_index",
)
DERIVED_JOINTS: tuple[str, ...] = ("neck", "pelvis")
CANONICAL_JOINTS: tuple[str, ...] = COCO17_JOINTS + EXTRA_JOINTS + DERIVED_JOINTS
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(CANONICAL_JOINTS)}

# The 12 body joints most pose tools share (shoulders, elbows, wrists, hips, knees, ankles).
BODY12_JOINTS: tuple[str, ...] = COCO17_JOINTS[5:17]

# BlazePose's 33 landmarks in MediaPipe order, and which canonical joint each one is.
BLAZEPOSE_LANDMARKS: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_pinky", "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)

BODY_GRAPH_EDGES: tuple[tuple[str, str], ...] = (
    ("nose", "neck"), ("neck", "left_shoulder"), ("neck", "right_shoulder"),
    ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
    ("neck", "pelvis"), ("pelvis", "left_hip"), ("pelvis", "right_hip"),
    ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
    ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
)
# Extra segments drawn on images (face, hands, feet, the shoulder and hip lines).
DRAWING_EDGES: tuple[tuple[str, str], ...] = BODY_GRAPH_EDGES + (
    ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"),
    ("left_shoulder", "left_hip"), ("right_shoulder", "right_hip"),
    ("nose", "left_eye"), ("nose", "right_eye"), ("left_eye", "left_ear"),
    ("right_eye", "right_ear"), ("left_wrist", "left_index"), ("right_wrist", "right_index"),
    ("left_ankle", "left_heel"), ("left_ankle", "left_foot_index"),
    ("left_heel", "left_foot_index"), ("right_ankle", "right_heel"),
    ("right_ankle", "right_foot_index"), ("right_heel", "right_foot_index"),
)

# Left/right swap used to mirror a skeleton (left-handed players).
MIRROR_PAIRS: dict[str, str] = {
    name: (name.replace("left_", "right_") if name.startswith("left_")
           else name.replace("right_", "left_") if name.startswith("right_") else name)
    for name in CANONICAL_JOINTS
}


class NodeClass(str, Enum):
    END = "end point"
    ORDINARY = "ordinary point"
    CONNECTION = "connection point"


def node_degrees(edges: tuple[tuple[str, str], ...] = BODY_GRAPH_EDGES) -> dict[str, int]:
    """Number of links of each joint in the skeleton graph."""
    degrees: dict[str, int] = {}
    for a, b in edges:
        degrees[a] = degrees.get(a, 0) + 1
        degrees[b] = degrees.get(b, 0) + 1
    return degrees


def node_classes(edges: tuple[tuple[str, str], ...] = BODY_GRAPH_EDGES) -> dict[str, NodeClass]:
    """The paper's node class of each joint: 1 link = end, 2 = ordinary, 3+ = connection."""
    return {
        joint: NodeClass.END if degree == 1
        else NodeClass.ORDINARY if degree == 2 else NodeClass.CONNECTION
        for joint, degree in node_degrees(edges).items()
    }


def to_canonical(points: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(T, K, 3) points of the joints `names` -> (T, J, 3) on `CANONICAL_JOINTS`."""
    out = np.full((points.shape[0], len(CANONICAL_JOINTS), 3), np.nan)
    out[..., 2] = 0.0
    for k, name in enumerate(names):
        if name in JOINT_INDEX:
            out[:, JOINT_INDEX[name]] = points[:, k]
    derived = [name for name in DERIVED_JOINTS if name not in names]
    return add_derived_joints(out, derived) if derived else out


def canonical_world(world: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(T, K, 3) 3D positions of the joints `names` -> (T, J, 3) on `CANONICAL_JOINTS` (neck
    and pelvis the midpoints of shoulders and hips when absent)."""
    out = np.full((world.shape[0], len(CANONICAL_JOINTS), 3), np.nan)
    for k, name in enumerate(names):
        if name in JOINT_INDEX:
            out[:, JOINT_INDEX[name]] = world[:, k]
    for derived, (a, b) in (("neck", ("left_shoulder", "right_shoulder")),
                            ("pelvis", ("left_hip", "right_hip"))):
        if derived not in names:
            out[:, JOINT_INDEX[derived]] = (out[:, JOINT_INDEX[a]] + out[:, JOINT_INDEX[b]]) / 2
    return out


def add_derived_joints(points: np.ndarray,
                       joints: tuple[str, ...] | list[str] = DERIVED_JOINTS) -> np.ndarray:
    """Fill `neck` and `pelvis` as the midpoints of shoulders and hips (min confidence)."""
    for derived, (a, b) in (("neck", ("left_shoulder", "right_shoulder")),
                            ("pelvis", ("left_hip", "right_hip"))):
        if derived not in joints:
            continue
        ia, ib, k = JOINT_INDEX[a], JOINT_INDEX[b], JOINT_INDEX[derived]
        points[:, k, :2] = (points[:, ia, :2] + points[:, ib, :2]) / 2
        points[:, k, 2] = np.minimum(points[:, ia, 2], points[:, ib, 2])
    return points
