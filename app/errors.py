"""4xx answers that name the offending field, in the shape of FastAPI's own 422 (``detail[].loc``)."""

from __future__ import annotations

import math
from typing import Any

from fastapi import HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError


def field_error(status: int, loc: list[Any], msg: str, kind: str = "value_error",
                headers: dict[str, str] | None = None) -> HTTPException:
    return HTTPException(status, detail=[{"loc": loc, "msg": msg, "type": kind}], headers=headers)


def validation_error(error: ValidationError, prefix: list[Any]) -> HTTPException:
    """A pydantic error raised inside a route, as a 422 whose ``loc`` starts with ``prefix``."""
    detail = [{"loc": [*prefix, *e["loc"]], "msg": e["msg"], "type": e["type"]} for e in error.errors()]
    return HTTPException(422, detail=detail)


def _json_safe(value: Any, depth: int = 0) -> Any:
    """``value`` with non-finite floats as strings and anything else JSON cannot hold as its repr."""
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if depth > 8:
        return repr(value)[:200]
    if isinstance(value, (list, tuple)):
        return [_json_safe(v, depth + 1) for v in value]
    if isinstance(value, dict):
        return {str(k): _json_safe(v, depth + 1) for k, v in value.items()}
    return repr(value)[:200]


async def request_validation_handler(request: Request, exc: RequestValidationError) -> JSONResponse:
    """FastAPI's 422 (``detail[].loc`` names the field), safe for inputs such as NaN or Infinity."""
    detail = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")), "type": str(e.get("type", "")),
               "input": _json_safe(e.get("input"))} for e in exc.errors()]
    return JSONResponse({"detail": detail}, status_code=422)
