"""Server settings, read once from ``VDFP_*`` environment variables (documented in docs/api.md)."""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


class SettingsError(ValueError):
    pass


def _int(name: str, default: int, low: int = 0) -> int:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise SettingsError(f"{name} must be an integer, got {raw!r}") from None
    if value < low:
        raise SettingsError(f"{name} must be >= {low}, got {value}")
    return value


def _float(name: str, default: float, low: float = 0.0) -> float:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        value = float(raw)
    except ValueError:
        raise SettingsError(f"{name} must be a number, got {raw!r}") from None
    if not value >= low or value == float("inf"):
        raise SettingsError(f"{name} must be a finite number >= {low}, got {raw!r}")
    return value


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``; a name that is not an address counts as public."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Settings:
    data_dir: Path
    host: str = "127.0.0.1"
    max_jobs: int = 1
    token: str | None = None
    viewer_port: int = 8081
    viewer: bool = True
    stop_grace_s: float = 10.0
    worker_nice: int = 10
    max_body_bytes: int = 64 * 1024
    max_comparison_jobs: int = 32
    poll_interval_s: float = 0.1
    sse_ping_s: float = 15.0
    probe_cache_size: int = 8
    demo_dirs: tuple[Path, ...] = ()

    @property
    def db_path(self) -> Path:
        return self.data_dir / "jobs.sqlite3"

    @property
    def jobs_dir(self) -> Path:
        return self.data_dir / "jobs"

    @property
    def mutations_allowed_without_token(self) -> bool:
        return is_loopback(self.host)

    @classmethod
    def from_env(cls) -> Settings:
        data_dir = Path(os.environ.get("VDFP_DATA_DIR", "").strip() or "checkpoints").expanduser()
        if not data_dir.is_absolute():
            data_dir = Path.cwd() / data_dir
        data_dir = data_dir.resolve()
        # Demo run folders: <data_dir>/demo/*, and the repository's checkpoints/demo/* when the data directory
        # is elsewhere, so a fresh checkout always shows the shipped demos.
        demo_dirs = [data_dir / "demo"]
        repo_demo = (REPO_ROOT / "checkpoints" / "demo").resolve()
        if repo_demo != demo_dirs[0] and os.environ.get("VDFP_REPO_DEMOS", "1") != "0":
            demo_dirs.append(repo_demo)
        return cls(
            data_dir=data_dir,
            host=os.environ.get("VDFP_HOST", "").strip() or "127.0.0.1",
            max_jobs=_int("VDFP_MAX_JOBS", os.cpu_count() or 1),
            token=os.environ.get("VDFP_TOKEN") or None,
            viewer_port=_int("VDFP_VIEWER_PORT", 8081, low=0),
            viewer=os.environ.get("VDFP_VIEWER", "1").strip().lower() not in ("0", "off", "false", "no"),
            stop_grace_s=_float("VDFP_STOP_GRACE", 10.0),
            worker_nice=min(19, _int("VDFP_WORKER_NICE", 10)),
            max_body_bytes=_int("VDFP_MAX_BODY", 64 * 1024, low=1024),
            max_comparison_jobs=_int("VDFP_MAX_COMPARISON_JOBS", 32, low=1),
            poll_interval_s=_float("VDFP_POLL_INTERVAL", 0.1, low=0.01),
            sse_ping_s=_float("VDFP_SSE_PING", 15.0, low=0.1),
            probe_cache_size=_int("VDFP_PROBE_CACHE", 8, low=1),
            demo_dirs=tuple(demo_dirs),
        )
