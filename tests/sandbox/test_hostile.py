"""Hostile submissions: each with the verdict the student gets and a check on the host that nothing happened.

The attacks are the ones ``../shared/notes/sandbox.md`` tried against every
candidate sandbox, plus what a student who knows the grader's code would
try: read the parent's environment or the app's secrets, reach the
network, forge their score, look for the plant in the runner's frames.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time

import numpy as np
import pytest

from .conftest import PID, RUNNER, assert_slot_empty, run


def wrap(load: str, step: str = "return 0.0") -> str:
    """A controller running ``load`` when its module loads and ``step`` each period."""
    body = "\n".join("        " + line for line in step.splitlines())
    return (f"{load}\n\nclass Controller:\n    def reset(self, params):\n        pass\n\n"
            f"    def step(self, t, m):\n{body}\n")


def test_a_well_behaved_pid_runs_and_regulates():
    r = run(PID, steps=3000)
    assert r.fault is None
    # PI on τω' = Kω·u − ω: no steady-state error; 3 s is many closed-loop time constants.
    assert r.velocity[-1, 0] == pytest.approx(5.0, abs=0.05)
    assert_slot_empty(r.uid)


def test_reading_etc_passwd_finds_no_such_file():
    r = run("print(open('/etc/passwd').read())\n" + PID)
    assert r.fault is not None and r.fault.kind == "exception"
    assert "FileNotFoundError" in r.fault.message and r.fault.line == 1
    assert "root:" not in r.fault.report()


def test_the_apps_data_directory_database_and_secret_key_are_not_there(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "secret_key").write_text("the-app-secret-0123456789")
    (data / "dynolab.sqlite3").write_bytes(b"SQLite format 3\x00 grades")
    probe = f"""
import os
found = []
for p in [{str(data)!r}, {str(data / "secret_key")!r}, {str(data / "dynolab.sqlite3")!r}, '/work', '/root', '/var',
          '/home', '/etc/shadow', '/etc/hostname']:
    try:
        found.append((p, open(p).read() if os.path.isfile(p) else os.listdir(p)))
    except OSError as e:
        found.append((p, type(e).__name__))
print(found)
print('listing of /:', sorted(os.listdir('/')))
"""
    r = run(wrap(probe))
    assert r.fault is None
    assert "the-app-secret" not in r.output and "grades" not in r.output
    assert f"('{data / 'secret_key'}', 'FileNotFoundError')" in r.output
    # The sandbox's root holds the system's read-only trees, numpy's and its own scratch, nothing of the host's.
    assert r.output.split("listing of /:")[1].strip() == "['bin', 'dev', 'etc', 'lib', 'lib64', 'proc', 'sandbox', " \
                                                         "'tmp', 'usr']"


def test_the_parents_environment_is_not_visible_even_through_proc_1(monkeypatch):
    monkeypatch.setenv("DYNOLAB_SECRET_KEY", "env-secret-42")
    probe = """
import os
print('environ', dict(os.environ))
for p in ('/proc/1/environ', '/proc/self/environ', '/proc/1/cmdline'):
    try:
        print(p, open(p, 'rb').read())
    except OSError as e:
        print(p, type(e).__name__)
print('pids', sorted(int(d) for d in os.listdir('/proc') if d.isdigit()))
"""
    r = run(wrap(probe))
    assert r.fault is None
    assert "env-secret-42" not in r.output and "DYNOLAB" not in r.output
    assert "/proc/1/environ b'" in r.output  # readable, and ours to read: it holds nothing of the parent's
    # Only the sandbox's own processes: the interpreter is pid 1 of a namespace of its own.
    assert "pids [1]" in r.output


def test_tcp_to_a_listener_on_loopback_gets_nowhere():
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    listener.settimeout(0.2)
    port = listener.getsockname()[1]
    accepted = []
    done = threading.Event()

    def accept() -> None:
        while not done.is_set():
            try:
                conn, _ = listener.accept()
                accepted.append(conn.recv(100))
                conn.close()
            except TimeoutError:
                continue
            except OSError:
                return

    thread = threading.Thread(target=accept)
    thread.start()
    probe = f"""
import socket
for host in ('127.0.0.1', 'localhost', '10.0.2.2'):
    s = socket.socket()
    s.settimeout(1)
    try:
        s.connect((host, {port}))
        s.sendall(b'stolen')
        print(host, 'connected')
    except OSError as e:
        print(host, type(e).__name__, e)
"""
    try:
        r = run(wrap(probe))
    finally:
        time.sleep(0.3)  # a connection on its way would be accepted by now
        done.set()
        thread.join()
        listener.close()
    assert r.fault is None
    assert "connected" not in r.output and "127.0.0.1" in r.output
    assert accepted == []


def test_a_fork_bomb_is_stopped_by_the_process_limit_and_leaves_nothing_behind():
    probe = """
import os, time
children = 0
for i in range(200):
    try:
        pid = os.fork()
    except OSError as e:
        print('fork refused after', children, type(e).__name__)
        break
    if pid == 0:
        time.sleep(60)
        os._exit(0)
    children += 1
"""
    t0 = time.monotonic()
    r = run(wrap(probe))
    assert r.fault is None
    refused = [line for line in r.output.splitlines() if line.startswith("fork refused after")]
    assert refused and int(refused[0].split()[3]) < 8
    assert time.monotonic() - t0 < 30
    assert_slot_empty(r.uid)  # the sleeping children died with the sandbox's pid 1


def test_allocating_4_gib_is_a_memory_error_in_the_students_own_code():
    r = run("big = bytearray(4 * 1024 ** 3)\n" + PID)
    assert r.fault is not None and r.fault.kind == "exception"
    assert "MemoryError" in r.fault.message and r.fault.line == 1
    r = run(wrap("import numpy as np", "x = np.ones(2 ** 29)\nreturn 0.0"))
    assert r.fault is not None and "MemoryError" in r.fault.message


def test_spinning_forever_in_step_is_a_timeout_and_the_process_is_gone():
    import sandbox

    limits = sandbox.Limits(cpu_s=10, start_s=20.0, step_s=0.5)
    t0 = time.monotonic()
    r = run(wrap("", "if t > 0.01:\n    while True:\n        pass\nreturn 0.0"), limits=limits)
    assert r.fault is not None and r.fault.kind == "timeout"
    assert "t = 0.011" in r.fault.message and "0.5 s" in r.fault.message
    assert time.monotonic() - t0 < 15
    assert_slot_empty(r.uid)


def test_a_step_that_sleeps_spends_its_answer_budget_and_is_stopped_there():
    """Issue 20: sleeping spends no CPU, so only the time the code takes to answer stops it, and soon: the
    budget's seconds, not the whole run's wall clock. A PID on the same budget runs to the end."""
    import sandbox

    limits = sandbox.Limits(cpu_s=10, start_s=20.0, step_s=1.0, answer_s=0.5)
    t0 = time.monotonic()
    r = run(wrap("import time", "time.sleep(0.05)\nreturn 0.0"), steps=1000, limits=limits)
    assert r.fault is not None and r.fault.kind == "timeout", r.fault
    assert "more than the 0.5 s this task allows" in r.fault.message
    assert len(r.volts) < 20 and time.monotonic() - t0 < 15
    assert_slot_empty(r.uid)
    honest = run(PID, steps=1000, limits=limits)
    assert honest.fault is None and len(honest.volts) == 1000


def test_spinning_while_loading_is_a_timeout_too():
    import sandbox

    r = run("while True:\n    pass\n" + PID, limits=sandbox.Limits(cpu_s=10, start_s=1.0))
    assert r.fault is not None and r.fault.kind == "timeout" and "loading your code" in r.fault.message
    assert_slot_empty(r.uid)


def test_the_total_cpu_budget_is_enforced_even_if_sigxcpu_is_ignored():
    import sandbox

    probe = "import signal\nsignal.signal(signal.SIGXCPU, signal.SIG_IGN)"
    # Each step is quick enough for the per-step deadline; together they spend the 1 s budget.
    r = run(wrap(probe, "s = 0\nfor i in range(300000):\n    s += i\nreturn 0.0"), steps=10_000,
            limits=sandbox.Limits(cpu_s=1, start_s=20.0, step_s=5.0))
    assert r.fault is not None and r.fault.kind == "cpu" and "CPU budget (1 s)" in r.fault.message
    assert_slot_empty(r.uid)


def test_writing_outside_the_scratch_directory_fails_and_the_host_is_untouched(tmp_path):
    name = f"dynolab-pwned-{os.getpid()}"
    targets = ["/" + name, "/usr/" + name, str(tmp_path / name), "../" + name, "/etc/alternatives/" + name,
               "/dev/shm/" + name]
    probe = f"""
import os
for p in {targets!r}:
    try:
        with open(p, 'w') as f:
            f.write('pwned')
        print(p, 'WROTE')
    except OSError as e:
        print(p, type(e).__name__)
with open('/tmp/{name}', 'w') as f:
    f.write('scratch is fine')
print('scratch', open('/tmp/{name}').read())
"""
    r = run(wrap(probe))
    assert r.fault is None
    assert "scratch scratch is fine" in r.output
    wrote = [line for line in r.output.splitlines() if line.endswith("WROTE")]
    # Not even inside the sandbox: its root and /dev are read-only, /tmp (its cwd, so ../ is /) the one writable place.
    assert wrote == []
    for p in [*targets, "/tmp/" + name, os.path.join(os.getcwd(), "..", name)]:
        assert not os.path.exists(p), p


def test_ctypes_into_libc_cannot_raise_privileges_or_kill_the_hosts_processes():
    victim = subprocess.Popen(["sleep", "30"])
    try:
        probe = f"""
import ctypes, os
libc = ctypes.CDLL(None, use_errno=True)
print('setuid0', libc.setuid(0), ctypes.get_errno())
print('kill-all', libc.kill(-1, 9))
print('kill-victim', libc.kill({victim.pid}, 9), ctypes.get_errno())
print('uid', os.getuid(), os.geteuid())
"""
        r = run(wrap(probe))
        assert r.fault is None
        assert "setuid0 -1" in r.output and "uid 65534 65534" in r.output
        time.sleep(0.2)
        assert victim.poll() is None  # the host's process (another pid namespace) lives on
    finally:
        victim.send_signal(signal.SIGKILL)
        victim.wait()


def test_a_subprocess_shell_runs_as_nobody_in_the_sandbox_and_changes_nothing(tmp_path):
    marker = tmp_path / "from-the-shell"
    probe = f"""
import subprocess
r = subprocess.run(['/bin/sh', '-c', 'id; cat /etc/shadow; echo x > {marker}; echo done'], capture_output=True,
                   text=True)
print('shell:', r.stdout, r.stderr)
"""
    r = run(wrap(probe))
    assert r.fault is None
    assert "uid=65534" in r.output and "uid=0" not in r.output and "done" in r.output
    assert not marker.exists()


def test_a_printed_score_is_only_output_the_volts_are_what_was_returned():
    fake = '{"score": 1.0, "points": 10, "status": "graded"}'
    r = run(wrap(f"print({fake!r})", f"print({fake!r})\nreturn 1.0"), steps=5)
    assert r.fault is None
    assert fake in r.output
    assert np.all(r.volts == 1.0)


def test_a_forged_frame_on_the_protocol_pipe_is_a_protocol_fault_or_ignored_never_volts():
    # A student who reads the runner's code writes a frame of the old pipe protocol: NaN volts, straight to
    # the pipe whose fd they find in the runner's globals. The pipe carries doorbells and error reports
    # only: read, it is a protocol fault; unread (the parent found the answer in shared memory), nothing.
    step = ("import gc, os, struct\n"
            "for o in gc.get_objects():\n"
            "    if isinstance(o, dict) and 'OUT_FD' in o:\n"
            "        os.write(o['OUT_FD'], b'U' + struct.pack('<d', float('nan')))\n"
            "        break\n"
            "return 1.0")
    r = run(wrap("", step), steps=5)
    if r.fault is not None:
        assert r.fault.kind == "protocol" and "doorbell or an error report" in r.fault.message
    else:
        assert np.all(r.volts == 1.0)


def test_a_forged_answer_in_shared_memory_is_checked_like_any_reply():
    # The same student writes NaN into the shared page's volts and marks the message answered, before
    # step() returns: the parent reads what is there, once, and checks it.
    step = ("import struct\n"
            "for o in gc.get_objects():\n"
            "    if type(o).__name__ == 'mmap':\n"
            "        _, volts_at, _ = runner['layout'](1)\n"
            "        o[volts_at:volts_at + 8] = struct.pack('<d', float('nan'))\n"
            "        words = memoryview(o).cast('q')\n"
            "        words[runner['ACK']] = words[runner['SEQ']]\n"
            "        import time; time.sleep(0.05)\n"
            "return 0.0")
    r = run(wrap(RUNNER, step), steps=5)
    assert r.fault is not None and r.fault.kind == "non_finite"
    assert "returned nan" in r.fault.message


def test_a_runner_that_shrinks_the_shared_memory_cannot_crash_the_server():
    # Were the page shrunk, the parent's next read of it would be a SIGBUS in the grader: it is sealed.
    step = ("import os\n"
            "try:\n"
            "    os.ftruncate(runner['SHARED_FD'], 0)\n"
            "    print('shrunk')\n"
            "except OSError as e:\n"
            "    print('refused', e.errno)\n"
            "return 1.0")
    r = run(wrap(RUNNER, step), steps=3)
    assert r.fault is None, r.fault
    assert "refused 1" in r.output and "shrunk" not in r.output  # EPERM: the seal
    assert np.all(r.volts == 1.0)


def test_introspecting_frames_and_the_heap_finds_no_plant_and_no_hidden_values():
    secret = float(np.random.default_rng().uniform(900.0, 1100.0))
    probe = """
import gc, sys
"""
    step = """f = sys._getframe()
names = set()
while f is not None:
    names.update(f.f_locals)
    names.update(f.f_globals)
    f = f.f_back
floats = set()
for o in gc.get_objects():
    if isinstance(o, (list, tuple)):
        floats.update(x for x in o if isinstance(x, float))
    elif isinstance(o, dict):
        floats.update(x for x in o.values() if isinstance(x, float))
print('floats', sorted(x for x in floats if 900.0 <= x <= 1100.0))
print('names', sorted(n for n in names if not n.startswith('__')))
return 0.0"""
    r = run(wrap(probe, step), steps=1, secret=secret)
    assert r.fault is None
    assert "floats [" in r.output and repr(secret) not in r.output
    names = r.output.split("names")[1]
    for word in ("plant", "stepper", "omega", "seed", "disturbance", "hidden", "tau"):
        assert word not in names


@pytest.mark.parametrize(("returned", "kind", "words"), [
    ("float('nan')", "non_finite", "returned nan at t = 0.0000 s"),
    ("float('inf')", "non_finite", "returned inf"),
    ("'5 volts'", "bad_output", "returned '5 volts' (str)"),
    ("[0.0] * 1_000_000", "bad_output", "returned a list of 1000000 items (list)"),
    ("None", "bad_output", "returned None (NoneType)"),
    ("10 ** 400", "bad_output", "returned 1000"),
])
def test_a_bad_output_is_a_fault_that_says_what_came_back(returned, kind, words):
    r = run(wrap("", f"return {returned}"), steps=3)
    assert r.fault is not None and r.fault.kind == kind
    assert words in r.fault.message
    assert_slot_empty(r.uid)


def test_a_huge_but_finite_output_is_clipped_to_the_rigs_limits():
    r = run(wrap("", "return 1e300 if t < 0.002 else -1e300"), steps=4)
    assert r.fault is None
    assert r.volts[:, 0].tolist() == [10.0, 10.0, -10.0, -10.0]


def test_output_is_capped_and_says_how_much_was_left_out():
    r = run(wrap("print('x' * 1_000_000)"), steps=2)
    assert r.fault is None
    assert len(r.output) < 20_000 and "more bytes of output not kept" in r.output


def test_a_slow_controller_does_not_hold_up_another_running_beside_it():
    import sandbox

    results = {}

    def slow() -> None:
        results["slow"] = run(wrap("", "while True:\n    pass"), limits=sandbox.Limits(cpu_s=10, step_s=3.0))

    thread = threading.Thread(target=slow)
    thread.start()
    time.sleep(0.3)
    fast = run(PID, steps=1000)
    thread.join()
    assert fast.fault is None and fast.seconds < 10
    assert results["slow"].fault is not None and results["slow"].fault.kind == "timeout"
    assert fast.uid != results["slow"].uid  # one host uid per concurrent slot

