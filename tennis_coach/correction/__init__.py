"""Correction: expert references, tracking-model targets, deviations, scores and advice."""
