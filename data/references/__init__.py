"""The shipped expert reference library (data package `tennis_coach.references`)."""
