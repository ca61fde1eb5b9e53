"""schemathesis over the OpenAPI schema: no generated request gets a server error.

It runs against the ``VDFP_MAX_JOBS=0`` server, so the jobs it creates stay queued and never train. The SSE
stream (endless by design) and the 3D view's routes (another part; off in these servers) are left out.
schemathesis' pytest plugin (``from_fixture``) does not run under pytest 9, so each operation's strategy is
driven by hypothesis here, 30 examples per operation.
"""

from __future__ import annotations

import re

import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error

EXCLUDED = re.compile(r"^/api/(events|viewer)")


def test_no_request_gets_a_server_error(idle_server):
    schema = schemathesis.openapi.from_url(f"{idle_server.url}/openapi.json")
    jobs_before = len(idle_server.client.get("/api/jobs").json())
    tested = []
    for result in schema.get_all_operations():
        operation = result.ok()
        if EXCLUDED.match(operation.path):
            continue

        @given(case=operation.as_strategy())
        @settings(max_examples=30, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        def no_server_error(case):
            response = case.call(timeout=30)
            case.validate_response(response, checks=[not_a_server_error])

        no_server_error()
        tested.append(f"{operation.method.upper()} {operation.path}")
    assert {"POST /api/jobs", "POST /api/comparisons", "PATCH /api/jobs/{job_id}",
            "POST /api/jobs/{job_id}/value-probe"} <= set(tested)
    assert len(idle_server.client.get("/api/jobs").json()) > jobs_before  # valid requests got through too
    assert idle_server.client.get("/api/health").json()["jobs_running"] == 0
