"""The HTML pages and downloads: classes, a class (students, sessions, Table 1 and Table 2), a
student (uploads, progress, trends), a clip (video, strokes, side by side) and the exports."""

from __future__ import annotations

import json

from fastapi import APIRouter, Form, Request
from fastapi.responses import FileResponse, RedirectResponse, Response

from tennis_coach.web import catalog, clip_page, views
from tennis_coach.web.api import shown_error
from tennis_coach.web.context import Context, page
from tennis_coach.web.svg import line_chart

router = APIRouter()


def _context(request: Request) -> Context:
    return request.app.state.context


def _see(url: str) -> RedirectResponse:
    return RedirectResponse(url, status_code=303)


@router.get("/")
def index(request: Request) -> Response:
    ctx = _context(request)
    with ctx.sessions() as db:
        classes = catalog.all_classes(db)
        return page(request, "index.html", classes=classes, cluster_error=ctx.runner.error)


@router.post("/classes")
def create_class(request: Request, name: str = Form("")) -> Response:
    with _context(request).sessions.begin() as db:
        created = catalog.create_class(db, name)
        return _see(f"/classes/{created.id}")


@router.get("/classes/{class_id}")
def class_page(request: Request, class_id: int) -> Response:
    ctx = _context(request)
    with ctx.sessions() as db:
        school_class = catalog.get_class(db, class_id)
        tables = views.class_tables(school_class, ctx.records, ctx.data)
        clips = views.class_clips(school_class)
        pending = sum(c.analysis.status == "queued" for c in clips)
        return page(request, "class.html", cls=school_class, tables=tables, clips=clips,
                    pending=pending, csv=views.CSV_TABLES)


@router.post("/classes/{class_id}/students")
def add_student(request: Request, class_id: int, name: str = Form(""),
                handedness: str = Form("auto"), height_m: str = Form(""),
                mass_kg: str = Form("")) -> Response:
    with _context(request).sessions.begin() as db:
        school_class = catalog.get_class(db, class_id)
        student = catalog.add_student(db, school_class, name, handedness, height_m, mass_kg)
        return _see(f"/classes/{class_id}/students/{student.id}")


@router.post("/classes/{class_id}/sessions")
def add_session(request: Request, class_id: int, date: str = Form(""),
                label: str = Form("")) -> Response:
    with _context(request).sessions.begin() as db:
        catalog.add_session(db, catalog.get_class(db, class_id), date, label)
        return _see(f"/classes/{class_id}")


@router.get("/classes/{class_id}/students/{student_id}")
def student_page(request: Request, class_id: int, student_id: int, before: int | None = None,
                 after: int | None = None) -> Response:
    ctx = _context(request)
    with ctx.sessions() as db:
        student = catalog.get_student(db, class_id, student_id)
        sessions = student.school_class.sessions
        strokes = views.student_strokes(student, ctx.records, ctx.data)
        rows = views.session_scores(student, strokes)
        chosen = _two_sessions(db, class_id, sessions, before, after)
        effect = (views.teaching_between(strokes, chosen[0].label, chosen[1].label)
                  if chosen else None)
        return page(request, "student.html", student=student, cls=student.school_class,
                    sessions=sessions, rows=rows, chosen=chosen, effect=effect,
                    recurring=views.recurring_advice(strokes), n_strokes=len(strokes),
                    score_chart=_score_chart(rows), joint_chart=_joint_chart(rows))


def _two_sessions(db, class_id, sessions, before, after):
    """The chosen pair of sessions, or the first and last (None with fewer than two)."""
    if before is not None and after is not None:
        return (catalog.get_session(db, class_id, before),
                catalog.get_session(db, class_id, after))
    return (sessions[0], sessions[-1]) if len(sessions) >= 2 else None


def _score_chart(rows):
    labels = [r["session"].label for r in rows]
    return line_chart({"mean score": [(k, r["score"]) for k, r in enumerate(rows)]},
                      title="score per session", x_labels=labels, y_range=(0, 100))


def _joint_chart(rows):
    joints = list(dict.fromkeys(j for r in rows for j in r["joints"]))
    return line_chart({j: [(k, r["joints"].get(j)) for k, r in enumerate(rows)] for j in joints},
                      title="joint scores per session", x_labels=[r["session"].label
                                                                  for r in rows],
                      y_range=(0, 100), height=220)


@router.get("/classes/{class_id}/clips/{clip_id}")
def clip_view(request: Request, class_id: int, clip_id: int) -> Response:
    ctx = _context(request)
    with ctx.sessions() as db:
        clip = catalog.get_clip(db, class_id, clip_id)
        record = ctx.records.get(clip.analysis_key)
        shown = clip_page.clip_data(clip, record, ctx.data.video(clip.analysis_key).exists())
        shown["error"] = shown_error(ctx, clip)
        return page(request, "clip.html", clip=clip, cls=clip.student.school_class,
                    student=clip.student, shown=shown,
                    side_data=shown["side_by_side"])


@router.get("/classes/{class_id}/clips/{clip_id}/video")
def clip_video(request: Request, class_id: int, clip_id: int) -> Response:
    return _clip_file(request, class_id, clip_id, "video/mp4",
                      lambda ctx, key: ctx.data.video(key))


@router.get("/classes/{class_id}/clips/{clip_id}/report")
def clip_report(request: Request, class_id: int, clip_id: int) -> Response:
    return _clip_file(request, class_id, clip_id, "text/html",
                      lambda ctx, key: ctx.runner.store.report_path(key))


def _clip_file(request: Request, class_id: int, clip_id: int, media: str, path_of) -> Response:
    """A file of the clip's analysis (by key, never a client path); 404 until it exists."""
    ctx = _context(request)
    with ctx.sessions() as db:
        path = path_of(ctx, catalog.get_clip(db, class_id, clip_id).analysis_key)
    if not path.exists():
        raise catalog.NotFound(media)
    return FileResponse(path, media_type=media)


@router.get("/classes/{class_id}/report")
def class_report(request: Request, class_id: int) -> Response:
    ctx = _context(request)
    with ctx.sessions() as db:
        path = views.class_report(catalog.get_class(db, class_id), ctx.records, ctx.data)
    if path is None:
        raise catalog.NotFound("class report")
    return FileResponse(path, media_type="text/html")


@router.get("/classes/{class_id}/export/{name}.csv")
def class_csv(request: Request, class_id: int, name: str) -> Response:
    ctx = _context(request)
    if name not in views.CSV_TABLES:
        raise catalog.NotFound(name)
    with ctx.sessions() as db:
        tables = views.class_tables(catalog.get_class(db, class_id), ctx.records, ctx.data)
    if tables is None:
        raise catalog.NotFound("no finished clip")
    return _download(tables[name].to_csv(index=False), views.CSV_TABLES[name], "text/csv")


@router.get("/classes/{class_id}/export/class.json")
def class_json(request: Request, class_id: int) -> Response:
    ctx = _context(request)
    with ctx.sessions() as db:
        tables = views.class_tables(catalog.get_class(db, class_id), ctx.records, ctx.data)
    out = {} if tables is None else {name: json.loads(tables[name].to_json(orient="records"))
                                     for name in views.CSV_TABLES}
    return _download(json.dumps(out, indent=1), "class.json", "application/json")


@router.get("/classes/{class_id}/students/{student_id}/export.{kind}")
def student_export(request: Request, class_id: int, student_id: int, kind: str) -> Response:
    ctx = _context(request)
    if kind not in ("csv", "json"):
        raise catalog.NotFound(kind)
    with ctx.sessions() as db:
        student = catalog.get_student(db, class_id, student_id)
        if kind == "csv":
            return _download(views.student_csv(student, ctx.records, ctx.data),
                             f"student-{student_id}.csv", "text/csv")
        return _download(json.dumps(views.student_export(student, ctx.records, ctx.data),
                                    indent=1), f"student-{student_id}.json", "application/json")


def _download(body: str, name: str, media: str) -> Response:
    return Response(body, media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})
