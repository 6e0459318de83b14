"""The coach's web app (`tennis-coach serve`, issue 21): classes, students, sessions, clip
uploads analyzed in the background on the evaluation engine, and the pages that show them.

A command layer on top of the stages (no stage imports it): `db` (SQLite through SQLAlchemy,
schema version and migrations), `storage` (the data folder: content-named clips, uploads
checked by content), `task` (what a Dask worker runs for one upload), `jobs` (the queue on the
Dask client), `views` (what the pages show, from the same table code as `tennis-coach
evaluate`), `app` (FastAPI routes), `server` (start-up, lock, uvicorn), `demo` (the built-in
demo class).
"""
