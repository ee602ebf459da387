"""The one place where errors become HTTP: every 4xx has one shape,
``{"detail": "<field>: <what is wrong and what is allowed>", "field": "<path>"}``.

The services raise domain errors (:mod:`app.services.errors`), each mapped to its status here;
mocdqn's exceptions (UtilityError, TaskError, CheckpointError, SupportError, ConfigError and
plain ValueError) already start their message with the parameter name; `field_of` reads it back.
"""
from __future__ import annotations

import re

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from mocdqn import CheckpointError, ConfigError, SupportError, TaskError, UtilityError

from .services.errors import BadPath, Busy, DomainError, Invalid, LimitReached, NotFound, OutsideFolder, Unavailable

_FIELD = re.compile(r"^([A-Za-z_][\w.\-\[\]/]*)\s*:")
_PARAM = re.compile(r"parameter (?:name )?'([^']+)'")
MAX_DETAIL = 600        # messages echo the input; a 10 kB id or a 300-digit number is shortened in the middle
_UNPARSED = "There was an error parsing the body"     # FastAPI's words for a body json.loads chokes on


#: The HTTP status of each domain error.
STATUS: dict[type[DomainError], int] = {Invalid: 422, NotFound: 404, BadPath: 400, OutsideFolder: 403, Busy: 409,
                                        LimitReached: 429, Unavailable: 503}


def field_of(message: str, default: str = "body") -> str:
    m = _FIELD.match(message)
    return m.group(1) if m else default


def from_library(error: Exception, field: str | None = None) -> Invalid:
    """A mocdqn exception as an `Invalid` request; ``field`` overrides the name in the message."""
    message = str(error)
    if isinstance(error, UtilityError) or field == "utility":
        base = field or "utility"
        param = _PARAM.search(message)
        if "unknown name" in message:
            f = f"{base}.name"
        elif param and "unknown parameter" not in message:
            f = f"{base}.params.{param.group(1)}"
        else:
            f = base
        return Invalid(f, message if message.startswith(f"{f}:") else f"{f}: {message}")
    return Invalid(field or field_of(message), message)


LIBRARY_ERRORS = (UtilityError, TaskError, CheckpointError, SupportError, ConfigError, ValueError)


def _body(field: str, detail: str) -> dict:
    if len(detail) > MAX_DETAIL:
        head = max(MAX_DETAIL - 200, len(field) + 2)
        detail = f"{detail[:head]} ... {detail[-195:]}"
    return {"detail": detail, "field": field}


def _unparsed(error: BaseException | None) -> str:
    """Why a body is not JSON, for the failures that FastAPI reports only as 'an error parsing the body'."""
    if isinstance(error, UnicodeDecodeError):
        return "body: not valid JSON (not UTF-8 text)"
    if isinstance(error, RecursionError):
        return "body: not valid JSON (nested too deeply)"
    why = str(error).split(";")[0] if error is not None else ""
    return f"body: not valid JSON ({why or 'unreadable'})"


def _validation_detail(err: dict, allowed_fields: list[str] | None = None) -> tuple[str, str]:
    loc = [str(x) for x in err.get("loc", ()) if x not in ("body", "query", "path")]
    # union types add the branch name to the location ("list[int]", "function-after[...]"): drop them
    loc = [x for x in loc if not re.search(r"[\[\]]", x) and not x.startswith(("function-", "tagged-union"))]
    field = ".".join(loc) or "body"
    kind = err.get("type", "")
    msg = err.get("msg", "invalid value")
    if kind == "extra_forbidden":
        msg = "unknown field" + (f"; allowed: {', '.join(allowed_fields)}" if allowed_fields else "")
    elif kind == "json_invalid":
        field, msg = "body", f"not valid JSON ({err.get('ctx', {}).get('error', msg)})"
    elif kind == "missing":
        msg = "required"
    elif kind in ("finite_number",):
        msg = "must be a finite number (NaN and infinity are not allowed)"
    elif "input" in err and kind not in ("missing",):
        shown = repr(err["input"])
        msg = f"{msg}, got {shown[:80]}"
    return field, f"{field}: {msg}"


def install(app: FastAPI) -> None:
    @app.exception_handler(DomainError)
    async def _domain_error(request: Request, exc: DomainError):
        status = next(code for cls, code in STATUS.items() if isinstance(exc, cls))
        return JSONResponse(_body(exc.field, exc.message), status_code=status)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        errors = exc.errors()
        allowed = getattr(request.state, "allowed_fields", None)
        field, detail = _validation_detail(errors[0] if errors else {}, allowed)
        if len(errors) > 1:
            detail += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
        return JSONResponse(_body(field, detail), status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        if exc.status_code == 400 and detail == _UNPARSED:
            detail = _unparsed(exc.__cause__)
        field = "path" if exc.status_code in (404, 405) else field_of(detail)
        if not detail.startswith(f"{field}:"):
            detail = f"{field}: {detail}" + (f" ({request.url.path})" if exc.status_code == 404 else "")
        return JSONResponse(_body(field, detail), status_code=exc.status_code, headers=getattr(exc, "headers", None))

    for cls in LIBRARY_ERRORS:
        @app.exception_handler(cls)
        async def _library(request: Request, exc: Exception):
            err = from_library(exc)
            return JSONResponse(_body(err.field, err.message), status_code=STATUS[Invalid])
