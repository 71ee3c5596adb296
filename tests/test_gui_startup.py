"""``workbench gui`` refuses to start, in one line and exit 2, where Qt would abort."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def gui(*args, env_update=None, drop=()):
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(env_update or {})
    return subprocess.run([sys.executable, "-m", "workbench", "gui", *args], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=60)


@pytest.mark.parametrize("case, env_update, drop, expected", [
    ("no DISPLAY", {}, ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"), "DISPLAY is not set"),
    ("no X server", {"DISPLAY": ":787"}, ("QT_QPA_PLATFORM",), "cannot connect to the X server"),
    ("wayland without a socket", {"QT_QPA_PLATFORM": "wayland"}, ("WAYLAND_DISPLAY",),
     "WAYLAND_DISPLAY is not set"),
])
def test_no_usable_display_is_one_line_and_exit_2(case, env_update, drop, expected):
    p = gui(env_update=env_update, drop=drop)
    assert p.returncode == 2, (case, p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("workbench gui: ") and expected in lines[0]
    assert "Traceback" not in p.stderr and "Aborted" not in p.stderr


def test_missing_study_file_is_checked_before_qt_starts():
    code = ("import sys; from workbench.gui.commands import run; import argparse;"
            "rc = run(argparse.Namespace(study='no/such/study.toml', no_gl=True, screenshot=None));"
            "print(rc, 'PySide6' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=60)
    assert p.stdout.split() == ["2", "False"], p.stderr
    assert p.stderr.strip() == "workbench gui: no/such/study.toml: no such study file"


def test_display_check_accepts_the_offscreen_platform():
    from workbench.gui.commands import display_problem
    assert display_problem({"QT_QPA_PLATFORM": "offscreen"}) is None
    assert display_problem({}) is not None
