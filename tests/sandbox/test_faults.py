"""What a student reads when their controller fails: their own line, their own frames, and why."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

import sandbox
from sandbox import launcher
from tests.conftest import require_sandbox

from .conftest import PID, run


def test_a_syntax_error_names_its_line_and_shows_the_text():
    code = PID.replace("e = m.reference - m.velocity_rad_s", "e = m.reference - - * m.velocity_rad_s")
    r = run(code)
    assert r.fault is not None and r.fault.kind == "syntax" and r.fault.before_running
    assert r.fault.line == 8
    assert "SyntaxError (line 8)" in r.fault.message and "m.velocity_rad_s" in r.fault.message


def test_an_exception_shows_the_students_frames_only():
    code = PID.replace("return 2.0 * e + 10.0 * self.integral", "return self.law(e)") + """
    def law(self, e):
        return e / (self.integral * 0.0)
"""
    r = run(code)
    assert r.fault is not None and r.fault.kind == "exception" and not r.fault.before_running
    assert "ZeroDivisionError at t = 0.0000 s (scenario 0)" in r.fault.message
    report = r.fault.report()
    assert 'File "controller.py", line 10, in step' in report and "return self.law(e)" in report
    assert 'File "controller.py", line 13, in law' in report
    assert r.fault.line == 13
    # None of the runner's own frames (the student reads only their code).
    assert "serve" not in report and "_child" not in report and "<string>" not in report


def test_a_class_without_step_is_an_interface_fault_before_running():
    r = run("class Controller:\n    def reset(self, params):\n        pass\n")
    assert r.fault is not None and r.fault.kind == "interface" and r.fault.before_running
    assert "no method step()" in r.fault.message
    r = run("x = 1\n")
    assert r.fault is not None and "must define a class Controller" in r.fault.message


def test_reset_gets_each_scenarios_own_parameters():
    code = """
class Controller:
    def reset(self, params):
        self.v = params["gain"]
    def step(self, t, m):
        return self.v
"""
    require_sandbox()
    with sandbox.SandboxedController(code, [{"gain": 1.0}, {"gain": -2.0}, {"gain": 3.5}], (-10, 10)) as c:
        import numpy as np

        assert c.step(np.zeros((3, len(sandbox.FIELDS)))).tolist() == [1.0, -2.0, 3.5]


def test_code_too_long_is_refused_before_any_launch():
    with pytest.raises(sandbox.ControllerFault) as err:
        sandbox.SandboxedController("#" * (sandbox.MAX_CODE_BYTES + 1), [{}], (-10, 10))
    assert err.value.kind == "too_large" and err.value.before_running


def test_without_bubblewrap_the_code_is_refused_never_run_unsandboxed(tmp_path):
    marker = tmp_path / "ran"
    code = f"open({str(marker)!r}, 'w').write('ran unsandboxed')\n" + PID
    config = sandbox.SandboxConfig(python=sandbox.default_config().python, bwrap=str(tmp_path / "no-bwrap"))
    with pytest.raises(sandbox.SandboxUnavailable) as err:
        sandbox.SandboxedController(code, [{"sample_period_s": 1e-3}], (-10, 10), config=config).start()
    assert "bubblewrap (bwrap) is not installed" in str(err.value)
    assert not marker.exists()


def test_a_bubblewrap_that_cannot_start_is_said_so():
    # A bwrap that fails as a kernel without user namespaces makes it fail (where the slot's uid can run it).
    directory = Path(tempfile.mkdtemp(prefix="fake-bwrap-"))
    try:
        directory.chmod(0o755)
        fake = directory / "bwrap"
        fake.write_text("#!/bin/sh\necho 'bwrap: No permissions to create new namespace' >&2\nexit 1\n")
        fake.chmod(0o755)
        config = sandbox.SandboxConfig(python=sandbox.default_config().python, bwrap=str(fake))
        with pytest.raises(sandbox.SandboxUnavailable) as err:
            sandbox.SandboxedController(PID, [{"sample_period_s": 1e-3}], (-10, 10), config=config).start()
        assert "bubblewrap could not start: bwrap: No permissions to create new namespace" in str(err.value)
    finally:
        shutil.rmtree(directory)


def test_a_server_whose_numpy_no_other_uid_can_reach_gets_a_root_owned_copy_the_code_imports(tmp_path):
    """A checkout under /root (0700): the slot's uid cannot pass it, so numpy is copied once where it can."""
    require_sandbox()
    import numpy as np

    site = Path(np.__file__).resolve().parent.parent
    hidden = tmp_path / "private" / "site-packages"  # pytest's basetemp is 0700: another uid cannot pass it
    hidden.mkdir(parents=True)
    (tmp_path / "private").chmod(0o700)
    for name in ("numpy", "numpy.libs"):
        if (site / name).exists():
            (hidden / name).symlink_to(site / name)
    assert not launcher.reachable_by_anyone(str(hidden))
    shared = Path(tempfile.mkdtemp(prefix="dynolab-shared-"))
    try:
        shared.chmod(0o755)
        copy = launcher.shared_numpy(hidden, root=shared / "sandbox")
        assert launcher.reachable_by_anyone(copy) and (Path(copy) / "numpy" / "__init__.py").is_file()
        assert launcher.shared_numpy(hidden, root=shared / "sandbox") == copy  # made once
        config = sandbox.SandboxConfig(python=sandbox.default_config().python, python_path=(copy,))
        code = "import numpy as np\n" + PID.replace("return ", "return float(np.float64(1.0)) * ", 1)
        with sandbox.SandboxedController(code, [{"sample_period_s": 1e-3}], (-10, 10), config=config) as c:
            u = c.step(np.zeros((1, len(sandbox.FIELDS))))
        assert np.isfinite(u).all()
        # A shared directory another user could write to is refused, never used.
        (shared / "sandbox").chmod(0o777)
        with pytest.raises(sandbox.SandboxUnavailable, match="writable by nobody else"):
            launcher.shared_numpy(hidden, root=shared / "sandbox")
    finally:
        shutil.rmtree(shared)
