"""The shipped stroke model and its card (data package `tennis_coach.models`)."""
