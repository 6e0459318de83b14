"""Report stage: plots and annotated videos (matplotlib and video writing imported on use)."""
