"""What the user runs: one module per command, each with `run(args)` for `tennis_coach.cli`.

Commands are the only code that prints, reads argparse options and names result files; they call
the stages below (`analysis`, `pipeline`, `classify`, `correction`, `evaluation`, `web`, ...),
which take and return typed objects. A module is imported only when its command runs, so
`tennis-coach --help` starts fast.
"""
