"""The coach's web app (`tennis-coach serve`, issue 21): classes, students, sessions, clip
uploads analyzed in the background on the evaluation engine, and the pages that show them.

A command layer on top of the stages (no stage imports it): `db` (SQLite through SQLAlchemy,
schema version and migrations), `storage` (the data folder; uploads checked by content, named
by hash), `catalog` (classes, students, sessions, uploads; lookups scoped to a class), `task`
(what a Dask worker runs for one upload), `jobs` (the queue on the Dask client), `views` and
`clip_page` (what the pages show, through the table code of `tennis-coach evaluate`), `svg`
(charts), `app`, `pages`, `api` (FastAPI), `server` (start-up, lock, uvicorn), `demo` (the
built-in demo class). docs/web.md tells the whole.
"""
