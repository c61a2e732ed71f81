"""schemathesis over the OpenAPI document, logged in as a student and as an
instructor: whatever the schema admits, and what it does not (negative
cases), the server answers without a 5xx."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis.generation import GenerationMode

SERVER_SETTINGS = {"max_sessions_per_student": 50, "max_live_per_student": 50}
#: Logging out would end the token the rest of the run uses.
SKIP = {("POST", "/api/v1/auth/logout")}


def operations(base_url: str):
    schema = schemathesis.openapi.from_url(base_url + "/openapi.json")
    for result in schema.get_all_operations():
        op = result.ok()
        if (op.method.upper(), op.path) not in SKIP:
            yield op


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE], ids=["valid", "invalid"])
def test_no_input_gives_a_server_error(sqlite_server, mode):
    headers = {role: sqlite_server.bearer(sqlite_server.add_user(f"fuzz-{role}-{mode.value}", role=role))
               for role in ("student", "instructor")}
    failures: list[tuple] = []
    tried = 0
    ops = list(operations(sqlite_server.base_url))
    assert len(ops) >= 10

    for op in ops:
        @given(op.as_strategy(generation_mode=mode))
        @settings(max_examples=10, deadline=None, derandomize=True, database=None,
                  suppress_health_check=list(HealthCheck))
        def run(case):
            for role, h in headers.items():
                r = case.call(base_url=sqlite_server.base_url, headers=h, timeout=30)
                if r.status_code >= 500:
                    failures.append((role, case.method, case.formatted_path, r.status_code, r.text[:200]))

        try:
            run()
        except Unsatisfiable:  # an operation with nothing to get wrong (no parameters, no body)
            assert mode is GenerationMode.NEGATIVE
            continue
        tried += 1
    assert tried >= 5 and not failures, failures[:5]
