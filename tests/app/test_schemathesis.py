"""schemathesis over the OpenAPI document, as a student and as an instructor, each aiming at a live session of
their own: whatever the document admits is accepted (no ST202), every answer is one the document lists (no
ST103), a method a path does not take is a 405 whose ``Allow`` names exactly those it does (ST204, ST205), and
nothing, valid or not, is a server error. Bounded: a few cases an operation, a mode and a role.

What no JSON Schema can say is said by the document otherwise and generated to match: a string format for a
lab sheet and for a controller's source; and a rig setup's checks between settings (``u_min_v < u_max_v``, a
table needs points: ``SettingSet.checks``) are left out of the setups sent, every value of which is still
the document's to admit."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.errors import Unsatisfiable
from schemathesis.checks import not_a_server_error
from schemathesis.core.failures import FailureGroup
from schemathesis.generation import GenerationMode
from schemathesis.generation.meta import CoverageScenario
from schemathesis.specs.openapi.checks import (
    allow_header_conformance,
    positive_data_acceptance,
    status_code_conformance,
    unsupported_method,
)
from schemathesis.specs.openapi.formats import unregister_string_format

from app.grading.schemas import LAB_SHEET_FORMAT
from app.schemas import CONTROLLER_FORMAT
from labs.builtin import sheet_path
from labs.builtin.pid_tuning.reference import pi_code
from sim.errors import SettingError
from sim.rigs import RIGS

SERVER_SETTINGS = {"max_sessions_per_student": 50, "max_live_per_student": 50}
#: Logging out would end the token the rest of the run uses.
SKIP = {("POST", "/api/v1/auth/logout")}
#: Deleting the role's session would leave the rest of its operations 404s: this one gets ids of nobody's.
UNPINNED = {("DELETE", "/api/v1/sessions/{session_id}")}
#: Cases an operation and a role: valid ones (the checks' weight is there), invalid ones.
EXAMPLES = {GenerationMode.POSITIVE: 5, GenerationMode.NEGATIVE: 3}
#: The operator lists loopback ports for boards (the emulator's): a socket the document admits is then accepted.
SERVER_SETTINGS = {"rig_allowed_addresses": ["127.0.0.1:1-65535", "localhost:1-65535", "[::1]:1-65535"]}
REFUSED_BEFORE = {"PATCH /api/v1/sessions/{session_id}", "POST /api/v1/hardware", "POST /api/v1/labs",
                  "POST /api/v1/labs/validate", "POST /api/v1/sessions", "PUT /api/v1/sessions/{session_id}/controller"}
#: The whole run's budget (s), both roles; the suite's share of two shared cores.
BUDGET_S = 120

METHOD_NAMES = ("DELETE", "GET", "HEAD", "OPTIONS", "PATCH", "POST", "PUT", "TRACE")
VALID = [not_a_server_error, positive_data_acceptance, status_code_conformance]
INVALID = [not_a_server_error, status_code_conformance]
METHODS = [not_a_server_error, unsupported_method, allow_header_conformance]


@pytest.fixture(scope="module", autouse=True)
def _formats() -> Iterator[None]:
    """What the document's own string formats hold: a lab sheet (a built-in one under a new id), a controller
    (the PI a student writes, with other gains). schemathesis cannot guess them; the document names them."""
    sheet = sheet_path("system_id").read_text(encoding="utf-8")
    ids = st.from_regex(r"fuzz_[a-z0-9]{1,12}", fullmatch=True)
    schemathesis.openapi.format(LAB_SHEET_FORMAT, ids.map(lambda i: sheet.replace("id: system_id\n", f"id: {i}\n", 1)))
    gains = st.floats(0.1, 10.0, allow_nan=False)
    schemathesis.openapi.format(CONTROLLER_FORMAT, st.builds(pi_code, gains, gains))
    yield
    for name in (LAB_SHEET_FORMAT, CONTROLLER_FORMAT):
        unregister_string_format(name)


def breaks_a_check_between_settings(rig: str, setup: object, base: dict | None) -> bool:
    """Whether ``setup``, each value admissible on its own over ``base`` (nested), fails one of the rig's checks
    between settings. Anything else wrong with it is the server's to judge against the document."""
    if rig not in RIGS or not isinstance(setup, dict):
        return False
    settings = RIGS[rig].settings
    try:
        values = settings.merge(setup, settings.validate(base) if base else None)
    except SettingError:
        return False
    try:
        settings.validate({}, values)
    except SettingError:
        return True
    return False


class Run:
    """Every case's response through the checks; what failed, by failure code, and what was accepted."""

    def __init__(self, base_url: str):
        self.base_url = base_url
        self.failures: dict[str, set[tuple[str, str, int, str]]] = defaultdict(set)
        #: The operations that answered a 2xx at least once.
        self.accepted: set[str] = set()
        #: Each role's session's setup as last answered: what a PATCH's setup is merged over.
        self.setups: dict[str, dict] = {}

    def summary(self) -> str:
        """Each failure code, how many operations (by role) it struck, and a few of them with the answer."""
        lines = []
        for code, found in sorted(self.failures.items()):
            struck = sorted({(role, op) for role, op, _, _ in found})
            lines.append(f"{code}: {len(struck)} operation(s) by role: {struck}")
            lines += [f"    {role} {op} → {status} {text}" for role, op, status, text in sorted(found)[:3]]
        return "\n".join(lines)

    def sendable(self, case, role: str) -> bool:
        body = case.body if isinstance(case.body, dict) else {}
        if case.method == "POST" and case.path == "/api/v1/sessions":
            return not breaks_a_check_between_settings(body.get("rig", ""), body.get("setup"), None)
        if case.method == "PATCH" and case.path == "/api/v1/sessions/{session_id}":
            return not breaks_a_check_between_settings("fractional", body.get("setup"), self.setups.get(role))
        return True

    def check(self, case, role: str, headers: dict[str, str], checks) -> None:
        response = case.call(base_url=self.base_url, headers=headers, timeout=30)
        if response.status_code < 300:
            self.accepted.add(case.operation.label)
        if response.status_code == 405:
            # schemathesis takes an empty `Allow` for one (ST204) and reads it only on OPTIONS (ST205).
            documented = {m.upper() for m in case.operation.schema[case.operation.path]} & set(METHOD_NAMES)
            allow = {m.strip() for value in response.headers.get("allow", []) for m in value.split(",") if m.strip()}
            if allow - {"HEAD"} != documented:
                self.failures["Allow"].add((role, case.operation.label, 405, f"Allow: {sorted(allow)}"))
        if case.method == "PATCH" and response.status_code == 200:
            self.setups[role] = response.json()["setup"]
        try:
            case.validate_response(response, checks=checks, headers=headers,
                                   transport_kwargs={"base_url": self.base_url, "headers": headers})
        except FailureGroup as group:
            for failure in group.exceptions:
                self.failures[failure.code].add((role, failure.operation, response.status_code, response.text[:160]))

    def fuzz(self, op, mode: GenerationMode, role: str, headers: dict[str, str], pins: dict[str, str],
             examples: int | None = None) -> bool:
        positive = mode is GenerationMode.POSITIVE
        checks = VALID if positive else INVALID
        cases = op.as_strategy(generation_mode=mode, path_parameters=pins or None)

        @given(cases.filter(lambda case: self.sendable(case, role)) if positive else cases)
        @settings(max_examples=examples or EXAMPLES[mode], deadline=None, derandomize=True, database=None,
                  suppress_health_check=list(HealthCheck))
        def run(case):
            self.check(case, role, headers, checks)

        try:
            run()
        except Unsatisfiable:  # an operation with nothing to get wrong (no parameters, no body)
            assert mode is GenerationMode.NEGATIVE
            return False
        return True

    def other_methods(self, schema, op, role: str, headers: dict[str, str], pins: dict[str, str]) -> None:
        """schemathesis' own probes of the methods the path does not document (OPTIONS among them)."""
        config = schema.config.generation_for(operation=op)
        for case in schema.iter_coverage_cases(op, generation_modes=[GenerationMode.NEGATIVE],
                                               generation_config=config):
            scenario = getattr(case.meta.phase.data, "scenario", None) if case.meta else None
            if scenario == CoverageScenario.UNSPECIFIED_HTTP_METHOD:
                case.path_parameters.update(pins)
                self.check(case, role, headers, METHODS)


def test_what_the_document_admits_is_accepted_and_every_answer_is_documented(sqlite_server):
    began = time.monotonic()
    roles = {}
    for role in ("student", "instructor"):
        headers = sqlite_server.bearer(sqlite_server.add_user(f"fuzz-{role}", role=role))
        with sqlite_server.client() as c:
            made = c.post("/sessions", json={"rig": "fractional"}, headers=headers)
        assert made.status_code == 201, made.text
        roles[role] = headers, made.json()["id"]

    run = Run(sqlite_server.base_url)
    tried = 0
    for role, (headers, session_id) in roles.items():
        # Fresh per role: schemathesis probes each path's undocumented methods once a schema.
        schema = schemathesis.openapi.from_url(sqlite_server.base_url + "/openapi.json")
        ops = [r.ok() for r in schema.get_all_operations()]
        ops = [op for op in ops if (op.method.upper(), op.path) not in SKIP]
        assert len(ops) >= 40
        for op in ops:
            pinned = "{session_id}" in op.path and (op.method.upper(), op.path) not in UNPINNED
            pins = {"session_id": session_id} if pinned else {}
            tried += run.fuzz(op, GenerationMode.POSITIVE, role, headers, pins)
            # Cases on ids of nobody's too: their 404s must be documented as well.
            if pins:
                run.fuzz(op, GenerationMode.POSITIVE, role, headers, {}, examples=2)
            run.fuzz(op, GenerationMode.NEGATIVE, role, headers, {})
            run.other_methods(schema, op, role, headers, pins)

    assert not run.failures, run.summary()
    assert tried >= 40
    # Not refused for the want of a session or a valid sheet: the operations the red team saw refuse valid
    # requests (issue 20) each took some.
    assert run.accepted >= REFUSED_BEFORE, REFUSED_BEFORE - run.accepted
    assert time.monotonic() - began < BUDGET_S
