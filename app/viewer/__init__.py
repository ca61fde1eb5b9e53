"""The 3D view: a MuJoCo episode drawn in the browser by viser (see docs/viewer.md).

- :mod:`app.viewer.geometry` — model geoms -> geometry specs, qpos -> body poses (pure functions);
- :mod:`app.viewer.scene` — the specs as viser nodes under one prefix, the per-frame pose update;
- :mod:`app.viewer.playback` — a view's cursor over an episode;
- :mod:`app.viewer.service` — :class:`ViewerService`: the viser server, views and browsers;
- :mod:`app.viewer.episodes` — job id, step and seed -> the value probe's episode.
"""

from app.viewer.service import UnknownViewError, ViewerService, check_view_key

__all__ = ["ViewerService", "UnknownViewError", "check_view_key"]
