"""Pose stage: the canonical skeleton, the `SkeletonSequence` exchange type, and pose backends."""

from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints
from tennis_coach.pose.skeleton import CANONICAL_JOINTS, NodeClass, node_classes

__all__ = ["CANONICAL_JOINTS", "NodeClass", "SkeletonSequence", "load_keypoints", "node_classes"]
