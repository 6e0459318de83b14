"""Finished clips under OUTDIR/.clips, so that a rerun does not compute them again.

`<key>.json` holds one clip's record (status, analysis, time taken) and `<key>.report.html` its
report page; both are written atomically (a killed run leaves only temporary files, which the
next run removes), the page first, so a record that exists always has its page. Each record
written appends its key to `computed.log`: a key found twice there was computed twice.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from tennis_coach.files import remove_stale_temp_files, write_atomic

STORE_FOLDER = ".clips"
LOG_NAME = "computed.log"


class ClipStore:
    """The finished clips of an output folder, by key."""

    def __init__(self, outdir: str | Path):
        self.folder = Path(outdir) / STORE_FOLDER
        self.folder.mkdir(parents=True, exist_ok=True)
        remove_stale_temp_files(self.folder)

    def get(self, key: str) -> dict[str, Any] | None:
        """The stored record of `key`, or None (also for an unreadable one: computed again)."""
        try:
            record = json.loads((self.folder / f"{key}.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return record if record.get("key") == key else None

    def put(self, record: dict[str, Any], report_html: str | None) -> None:
        """Store a finished clip's record and its report page."""
        key = record["key"]
        if report_html is not None:
            write_atomic(self.report_path(key), report_html)
        write_atomic(self.folder / f"{key}.json", json.dumps(record))
        with open(self.folder / LOG_NAME, "a", encoding="utf-8") as log:
            log.write(f"{key}\n")
            log.flush()
            os.fsync(log.fileno())

    def report_path(self, key: str) -> Path:
        return self.folder / f"{key}.report.html"

    def computed_keys(self) -> list[str]:
        """Every key ever written, in order (duplicates kept)."""
        log = self.folder / LOG_NAME
        return log.read_text(encoding="utf-8").split() if log.exists() else []
