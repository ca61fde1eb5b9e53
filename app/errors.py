"""4xx answers that name the offending field, in the shape of FastAPI's own 422 (``detail[].loc``)."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException
from pydantic import ValidationError


def field_error(status: int, loc: list[Any], msg: str, kind: str = "value_error",
                headers: dict[str, str] | None = None) -> HTTPException:
    return HTTPException(status, detail=[{"loc": loc, "msg": msg, "type": kind}], headers=headers)


def validation_error(error: ValidationError, prefix: list[Any]) -> HTTPException:
    """A pydantic error raised inside a route, as a 422 whose ``loc`` starts with ``prefix``."""
    detail = [{"loc": [*prefix, *e["loc"]], "msg": e["msg"], "type": e["type"]} for e in error.errors()]
    return HTTPException(422, detail=detail)
