"""The FastAPI application: the token check, error pages, and the routers
(`pages`: HTML pages and downloads; `api`: uploads and progress)."""

from __future__ import annotations

import secrets
from typing import Any
from urllib.parse import urlsplit

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import PlainTextResponse, Response
from sqlalchemy.exc import IntegrityError
from starlette.staticfiles import StaticFiles

from tennis_coach.web import api, pages
from tennis_coach.web.catalog import Invalid, NotFound
from tennis_coach.web.context import HERE, Context, page
from tennis_coach.web.storage import UploadRejected

TOKEN_COOKIE = "tennis_coach_token"


def create_app(context: Context) -> FastAPI:
    """The site on `context` (the job runner is started and stopped by the caller)."""
    app = FastAPI(title="tennis_coach", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.context = context
    app.mount("/static", StaticFiles(directory=str(HERE / "static")), name="static")
    app.include_router(pages.router)
    app.include_router(api.router)
    app.middleware("http")(_guard)
    app.add_exception_handler(NotFound, _not_found)
    app.add_exception_handler(Invalid, _invalid)
    app.add_exception_handler(UploadRejected, _rejected)
    app.add_exception_handler(RequestValidationError, _unparsed)
    app.add_exception_handler(IntegrityError, _conflict)
    return app


async def _guard(request: Request, call_next: Any) -> Response:
    """The token (when the site has one) and, for writes, a same-origin check."""
    context: Context = request.app.state.context
    given = request.query_params.get("token")
    set_cookie = False
    if context.token is not None:
        held = given or request.cookies.get(TOKEN_COOKIE) or _bearer(request)
        if held is None or not secrets.compare_digest(held, context.token):
            return PlainTextResponse("a valid token is needed: open the link `tennis-coach "
                                     "serve` printed", status_code=401)
        set_cookie = given is not None
    if request.method not in ("GET", "HEAD") and not _same_origin(request):
        return PlainTextResponse("refused: the request comes from another site",
                                 status_code=403)
    response = await call_next(request)
    if set_cookie:
        response.set_cookie(TOKEN_COOKIE, context.token, httponly=True, samesite="strict")
    return response


def _bearer(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    return header[7:] if header.lower().startswith("bearer ") else None


def _same_origin(request: Request) -> bool:
    """No Origin header (not a browser, or same-origin navigation) or the site's own host."""
    origin = request.headers.get("origin")
    return origin is None or urlsplit(origin).netloc == request.headers.get("host")


def _not_found(request: Request, error: Exception) -> Response:
    if request.url.path.startswith("/api/"):
        return PlainTextResponse("not found", status_code=404)
    return page(request, "error.html", 404, message="Not found.")


def _invalid(request: Request, error: Exception) -> Response:
    if request.url.path.startswith("/api/"):
        return PlainTextResponse(str(error), status_code=400)
    return page(request, "error.html", 400, message=str(error))


def _rejected(request: Request, error: Exception) -> Response:
    assert isinstance(error, UploadRejected)
    return PlainTextResponse(error.message, status_code=error.status)


def _unparsed(request: Request, error: Exception) -> Response:
    """A path or query value of the wrong type (an id that is not a number): no such page."""
    if request.method in ("GET", "HEAD"):
        return _not_found(request, error)
    return PlainTextResponse("bad request: a value is not of the expected type",
                             status_code=400)


def _conflict(request: Request, error: Exception) -> Response:
    """Two requests adding the same name at once: the second is refused like a duplicate."""
    return _invalid(request, Invalid("that name is already used in this class"))
