"""The JSON API the pages' scripts call: upload a clip to a student's session (the request
body is the file itself), and the analysis status and frame progress of clips."""

from __future__ import annotations

from typing import Any
from urllib.parse import unquote

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from tennis_coach.web import catalog, storage
from tennis_coach.web.context import Context
from tennis_coach.web.db import Clip

router = APIRouter(prefix="/api")


@router.post("/classes/{class_id}/students/{student_id}/sessions/{session_id}/clips")
async def upload(request: Request, class_id: int, student_id: int, session_id: int
                 ) -> dict[str, Any]:
    """Receive one clip (size-limited, checked by content), queue its analysis once."""
    ctx: Context = request.app.state.context
    await run_in_threadpool(_check_owner, ctx, class_id, student_id, session_id)
    name = storage.display_name(unquote(request.headers.get("x-file-name", "")))
    declared = request.headers.get("content-length")
    tmp, sha256, size = await storage.receive(
        request.stream(), ctx.data, int(declared) if declared and declared.isdigit() else None,
        ctx.max_upload_bytes)
    stored = await run_in_threadpool(storage.accept, tmp, sha256, size, ctx.data, name)
    clip_id, new = await run_in_threadpool(_add, ctx, class_id, student_id, session_id,
                                           stored, name)
    if new:
        ctx.runner.wake()
    return {"clip": clip_id, "new_analysis": new,
            "url": f"/classes/{class_id}/clips/{clip_id}",
            "status_url": f"/api/classes/{class_id}/clips/{clip_id}"}


def _check_owner(ctx: Context, class_id: int, student_id: int, session_id: int) -> None:
    """404 before reading the body when the student or session is not the class's."""
    with ctx.sessions() as db:
        catalog.get_student(db, class_id, student_id)
        catalog.get_session(db, class_id, session_id)


def _add(ctx: Context, class_id: int, student_id: int, session_id: int,
         stored: storage.StoredClip, name: str) -> tuple[int, bool]:
    with ctx.upload_lock, ctx.sessions.begin() as db:
        student = catalog.get_student(db, class_id, student_id)
        session = catalog.get_session(db, class_id, session_id)
        clip, new = catalog.add_upload(db, ctx.data, student, session, stored, name,
                                       ctx.options, ctx.fingerprint)
        analysis = clip.analysis
        if (not new and analysis.status == "failed"
                and ctx.runner.store.get(analysis.key) is None):  # a worker died: try again
            analysis.status, analysis.error, new = "queued", "", True
        return clip.id, new


@router.get("/classes/{class_id}/clips/{clip_id}")
def clip_status(request: Request, class_id: int, clip_id: int) -> dict[str, Any]:
    ctx: Context = request.app.state.context
    with ctx.sessions() as db:
        return status_of(ctx, catalog.get_clip(db, class_id, clip_id))


@router.get("/classes/{class_id}/students/{student_id}/clips")
def student_clips(request: Request, class_id: int, student_id: int) -> list[dict[str, Any]]:
    ctx: Context = request.app.state.context
    with ctx.sessions() as db:
        return [status_of(ctx, clip)
                for clip in catalog.get_student(db, class_id, student_id).clips]


def status_of(ctx: Context, clip: Clip) -> dict[str, Any]:
    """queued / running (with frames done of total) / done / failed (with the reason)."""
    analysis = clip.analysis
    done, total = ctx.runner.progress.get(analysis.key, (0, None))
    status = analysis.status
    if status == "queued" and analysis.key in ctx.runner.progress:
        status = "running"
    scores = []
    if status == "done":
        record = ctx.records.get(analysis.key) or {}
        scores = [s["correction"]["score"] for s in (record.get("analysis") or {}).get(
            "strokes", []) if s.get("correction") and s["correction"]["status"] == "scored"]
    return {"clip": clip.id, "status": status, "frames_done": done, "frames_total": total,
            "error": shown_error(ctx, clip) or ctx.runner.error, "scores": scores,
            "url": f"/classes/{clip.student.class_id}/clips/{clip.id}"}


def shown_error(ctx: Context, clip: Clip) -> str:
    """The analysis's one-line error as `tennis-coach analyze` gives it, naming the file as
    the teacher uploaded it instead of its stored name."""
    stored = str(ctx.data.clip(clip.analysis.blob))
    return clip.analysis.error.replace(stored, clip.upload_name)
