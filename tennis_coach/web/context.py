"""What every request of the web app shares: the `Context` (data folder, database, job runner,
limits) and the page templates."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import Request
from fastapi.responses import HTMLResponse
from fastapi.templating import Jinja2Templates
from sqlalchemy.orm import sessionmaker

from tennis_coach.evaluation.tasks import BatchOptions
from tennis_coach.web.jobs import JobRunner
from tennis_coach.web.storage import DEFAULT_MAX_UPLOAD_MB, DataFolder
from tennis_coach.web.views import Records

HERE = Path(__file__).resolve().parent
TEMPLATES = Jinja2Templates(directory=str(HERE / "templates"))  # autoescapes .html


@dataclass
class Context:
    """What every request needs: the data folder, database, job runner and limits."""

    data: DataFolder
    sessions: sessionmaker
    runner: JobRunner
    options: BatchOptions
    fingerprint: dict[str, Any]
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD_MB << 20
    token: str | None = None
    upload_lock: threading.Lock = field(default_factory=threading.Lock)
    records: Records = field(init=False)

    def __post_init__(self) -> None:
        self.records = Records(self.runner.store)


def page(request: Request, name: str, status: int = 200, **values: Any) -> HTMLResponse:
    """A template rendered with `values` (escaped)."""
    return TEMPLATES.TemplateResponse(request, name, values, status_code=status)
