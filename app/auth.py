"""Who may change things: with ``VDFP_TOKEN`` set, mutating routes need ``Authorization: Bearer <token>``;
a server bound to a non-loopback ``VDFP_HOST`` without a token refuses every mutation.

Reads stay open (the dashboard on 127.0.0.1 needs no token to look). Use ``Depends(require_write)`` on every
route that creates, changes or deletes anything.
"""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Request

from .deps import get_settings
from .errors import field_error
from .settings import Settings

AUTH_LOC = ["header", "Authorization"]


async def require_write(request: Request, settings: Annotated[Settings, Depends(get_settings)]) -> None:
    if settings.token:
        scheme, _, given = request.headers.get("authorization", "").partition(" ")
        if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode(), settings.token.encode()):
            raise field_error(401, AUTH_LOC, "this server needs 'Authorization: Bearer <VDFP_TOKEN>' for changes",
                              kind="auth", headers={"WWW-Authenticate": "Bearer"})
    elif not settings.mutations_allowed_without_token:
        raise field_error(403, AUTH_LOC, f"the server listens on {settings.host}, not a loopback address, and no "
                          "VDFP_TOKEN is set: changes are refused", kind="auth")
