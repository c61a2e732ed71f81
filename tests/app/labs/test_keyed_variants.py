"""Variants are the server's secret: drawn from its key file (0600, made on first start, kept across restarts)
per course offering, stable across attempts, redrawn only before a first submission — and the committed seed
(the offline attack) does not give them. The bench a lab session runs is the variant the grader knows."""

from __future__ import annotations

import json
import stat
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import labs
from app.settings import VARIANT_KEY_FILE

HERE = Path(__file__).resolve().parent
from tests.conftest import load_helper  # noqa: E402

H = load_helper("grading_helpers", HERE / "grading_helpers.py")

SERVER_SETTINGS = {"grading_workers": 1}
DYNOLAB = [sys.executable, "-c", "import sys; from app.cli import main; sys.exit(main())"]
SYSTEM_ID = labs.builtin_sheet("system_id")


@pytest.fixture(scope="module")
def course(live_server):
    name = f"kv-{id(live_server) % 100000}"
    _, teacher = live_server.user_client("instructor", name, "teacher")
    students = [live_server.user_client("student", name, n) for n in ("ann", "ben")]
    lab_id, source = H.copy_of("system_id", attempts=10, cooldown_s=0)
    H.upload_and_publish(teacher, source, name)
    yield {"name": name, "teacher": teacher, "students": students, "lab": lab_id, "source": source,
           "live": live_server}
    teacher.close()
    for _, c in students:
        c.close()


def _preview(course, student: str) -> dict:
    r = course["teacher"].get(f"/labs/{course['lab']}/preview", params={"student": student})
    assert r.status_code == 200, r.text
    return r.json()


def test_the_key_is_a_private_file_made_once_and_read_again(make_settings, tmp_path):
    first = make_settings(tmp_path).resolved()
    path = tmp_path / VARIANT_KEY_FILE
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert make_settings(tmp_path).resolved().variants_key == first.variants_key  # a restart: the same key
    assert first.variants_key != first.secret.encode()  # not the token key: a logout-all must not redraw
    assert make_settings(tmp_path / "other").resolved().variants_key != first.variants_key


def test_the_offline_attack_does_not_give_the_servers_variant(course):
    """With the public sheet and a username, the committed seed draws a variant — not the one the server uses."""
    sheet = labs.parse_sheet(course["source"])
    for name, _ in course["students"]:
        served = _preview(course, name)["variant"]
        offline = labs.draw_variant(sheet, name)
        assert set(served) == set(offline)
        assert all(served[p] != offline[p] for p in served), (served, offline)
        assert served == labs.draw_variant(sheet, name, H.server_source(course["live"], course["lab"], name))


def test_a_keyed_draw_differs_per_offering_and_key_and_is_stable():
    a = labs.KeyedSource(b"k1", "7", "system_id", "3.aa")
    assert labs.draw_variant(SYSTEM_ID, "ann", a) == labs.draw_variant(SYSTEM_ID, "ann", a)
    for other in (labs.KeyedSource(b"k1", "7", "system_id", "4.aa"), labs.KeyedSource(b"k1", "7", "system_id", "3.bb"),
                  labs.KeyedSource(b"k2", "7", "system_id", "3.aa"), labs.KeyedSource(b"k1", "8", "system_id", "3.aa")):
        assert labs.draw_variant(SYSTEM_ID, "ann", other) != labs.draw_variant(SYSTEM_ID, "ann", a)
    assert "k1" not in repr(a) and "key" not in a.describe()


def test_an_instructor_redraws_before_the_first_submission_and_not_after(course):
    teacher, (ann, a) = course["teacher"], course["students"][0]
    lab = course["lab"]
    assert a.get(f"/labs/{lab}").status_code == 200  # ann's variant is drawn and recorded
    before = _preview(course, ann)["variant"]
    # ann has her bench open and running on the old draw.
    r = a.post("/sessions", json={"rig": "fractional", "lab": lab, "run": True})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    r = a.post(f"/labs/{lab}/variants/redraw", json={"course": course["name"]})
    assert r.status_code == 403, r.text
    r = teacher.post(f"/labs/{lab}/variants/redraw", json={"course": "not-mine"})
    assert r.status_code == 403, r.text
    r = teacher.post(f"/labs/{lab}/variants/redraw", json={})
    assert r.status_code == 422 and r.json()["error"]["field"] == "course", r.text
    r = teacher.post(f"/labs/{lab}/variants/redraw", json={"course": course["name"]})
    assert r.status_code == 200, r.text
    assert r.json() == {"course": course["name"], "lab": lab, "discarded": 1, "sessions_reset": 1}
    after = _preview(course, ann)["variant"]
    assert after != before
    # Her open bench now runs the new draw (the one her grades will be on), stopped and at rest.
    bench = course["teacher"].get(f"/sessions/{sid}").json()
    assert bench["status"] == "stopped" and "drew the lab's variants anew" in bench["message"]
    for path, value in after.items():
        head, *rest = path.split(".")
        on_bench = bench["setup"][head]
        for part in rest:
            on_bench = on_bench[part]
        assert on_bench == pytest.approx(value), path
    a.delete(f"/sessions/{sid}")
    # Stable across attempts: both submissions carry the one variant, the one the preview shows.
    ids = [H.submit(a, lab, "brake", {"k_brake": 0.01}).json()["id"] for _ in range(2)]
    graded = [course["teacher"].get(f"/submissions/{H.wait_graded(a, i)['id']}").json() for i in ids]
    assert graded[0]["provenance"]["variant"] == graded[1]["provenance"]["variant"]
    from sim.settings import nest
    assert graded[0]["provenance"]["variant"] == nest(after)
    r = teacher.post(f"/labs/{lab}/variants/redraw", json={"course": course["name"]})
    assert r.status_code == 409, r.text
    err = r.json()["error"]
    assert err["code"] == "variants_in_use" and "2 submission(s)" in err["message"]
    assert _preview(course, ann)["variant"] == after


def test_the_lab_session_bench_is_the_graded_variant(course):
    teacher, (_, b) = course["teacher"], course["students"][1]
    lab = course["lab"]
    r = b.post("/sessions", json={"rig": "fractional", "lab": lab})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    bench = teacher.get(f"/sessions/{sid}").json()["setup"]
    r = H.submit(b, lab, "motor", {"K": 1.0, "tau": 0.1})
    assert r.status_code == 202, r.text
    H.wait_graded(b, r.json()["id"])
    graded = teacher.get(f"/submissions/{r.json()['id']}").json()
    drawn = graded["provenance"]["variant"]
    sheet = labs.parse_sheet(course["source"])
    for rnd in sheet.randomise:
        head, *rest = rnd.path.split(".")
        on_bench, in_grade = bench[head], drawn[head]
        for part in rest:
            on_bench, in_grade = on_bench[part], in_grade[part]
        assert on_bench == pytest.approx(in_grade), rnd.path
    # The grade records how the variant was drawn, never a seed that redraws it with public code.
    seeds = graded["provenance"]["seeds"]
    assert seeds["source"]["kind"] == "keyed" and "variant" not in seeds
    b.delete(f"/sessions/{sid}")


def test_offline_grading_names_its_variant_and_an_export_reproduces_the_servers_grade(course, tmp_path):
    teacher, (ann, a) = course["teacher"], course["students"][0]
    sheet_file = tmp_path / "sheet.md"
    sheet_file.write_text(course["source"], encoding="utf-8")
    answer = tmp_path / "answer.json"
    answer.write_text(json.dumps({"k_brake": 0.01}), encoding="utf-8")
    base = [*DYNOLAB, "lab", "grade", str(sheet_file), str(answer), "--task", "brake", "--student", ann]
    bare = subprocess.run(base, capture_output=True, text=True, timeout=120)
    assert bare.returncode == 2 and "--variant-seed" in bare.stderr and "--variant " in bare.stderr, bare.stderr
    seeded = subprocess.run([*base, "--variant-seed", str(SYSTEM_ID.seed)], capture_output=True, text=True,
                            timeout=120)
    assert seeded.returncode == 0, seeded.stderr
    assert json.loads(seeded.stdout)["provenance"]["seeds"]["source"] == {"kind": "sheet_seed",
                                                                           "seed": SYSTEM_ID.seed}
    export = tmp_path / "ann.json"
    export.write_text(json.dumps(_preview(course, ann)), encoding="utf-8")
    given = subprocess.run([*base, "--variant", str(export)], capture_output=True, text=True, timeout=120)
    assert given.returncode == 0, given.stderr
    offline = json.loads(given.stdout)
    sid = H.submit(a, course["lab"], "brake", {"k_brake": 0.01}).json()["id"]
    H.wait_graded(a, sid)
    served = teacher.get(f"/submissions/{sid}").json()
    assert [c["value"] for c in offline["checks"]] == [c["value"] for c in served["checks"]]
    assert [c["target"] for c in offline["checks"]] == [c["target"] for c in served["checks"]]
    assert offline["provenance"]["variant"] == served["provenance"]["variant"]
    wrong = subprocess.run([*base[:-1], "someone-else", "--variant", str(export)], capture_output=True, text=True,
                           timeout=120)
    assert wrong.returncode == 2 and "student" in wrong.stdout, (wrong.stdout, wrong.stderr)


def test_the_gradebooks_variant_export_is_the_servers_draw_for_instructors_only(course):
    teacher, (ann, a) = course["teacher"], course["students"][0]
    r = teacher.get(f"/courses/{course['name']}/labs/{course['lab']}/variants")
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["course"] == course["name"] and body["lab"] == course["lab"]
    by_name = {item["student"]: item for item in body["data"]}
    assert set(by_name) == {name for name, _ in course["students"]}
    for name, _ in course["students"]:
        preview = _preview(course, name)
        assert by_name[name]["variant"] == preview["variant"]
        assert by_name[name]["noise_seed"] == preview["noise_seed"]
    assert a.get(f"/courses/{course['name']}/labs/{course['lab']}/variants").status_code == 403
    assert teacher.get(f"/courses/{course['name']}/labs/no_such_lab/variants").status_code == 404
    assert ann in by_name


def test_a_redraw_racing_submissions_never_leaves_one_graded_on_a_replaced_variant(course):
    """Redraws and first submissions at once: each redraw is either before every submission (200) or refused
    (409), so each submission's recorded variant is the one its worker draws (else it writes a grader error)."""
    from concurrent.futures import ThreadPoolExecutor

    live, teacher = course["live"], course["teacher"]
    lab_id, source = H.copy_of("system_id", attempts=10, cooldown_s=0)
    H.upload_and_publish(teacher, source, course["name"])
    clients = [c for _, c in course["students"]]
    for c in clients:
        assert c.get(f"/labs/{lab_id}").status_code == 200

    def redraw(_: int) -> int:
        with live.client() as c:
            c.headers.update(teacher.headers)
            return c.post(f"/labs/{lab_id}/variants/redraw", json={"course": course["name"]}).status_code

    def submit(c: Any) -> str:
        r = H.submit(c, lab_id, "brake", {"k_brake": 0.01})
        assert r.status_code == 202, r.text
        return r.json()["id"]

    with ThreadPoolExecutor(6) as pool:
        redraws = [pool.submit(redraw, i) for i in range(4)]
        filed = [pool.submit(submit, c) for c in clients]
        codes = [f.result() for f in redraws]
        ids = [f.result() for f in filed]
    assert set(codes) <= {200, 409}, codes
    for sid, c in zip(ids, clients):
        graded = H.wait_graded(c, sid)
        assert graded["status"] == "graded", graded
    assert redraw(0) == 409
