"""Batch evaluation of a class (issue 8): roster -> every clip analyzed on Dask -> Table 1
(action correction), Table 2 (teaching effect), summary, plots and the class report.

One module per concern: `roster` (input), `tasks` (options and clip keys), `store` (finished
clips, resumable runs), `worker` (one clip in a worker process), `engine` (Dask), `tables`,
`teaching` (the teaching-effect formula), `plots`, `api` (`evaluate`).
"""

from tennis_coach.evaluation.api import ClassEvaluation, evaluate
from tennis_coach.evaluation.roster import Roster, RosterEntry, load_roster
from tennis_coach.evaluation.teaching import teaching_effect

__all__ = ["ClassEvaluation", "Roster", "RosterEntry", "evaluate", "load_roster",
           "teaching_effect"]
