"""The README's test command runs on pytest-xdist workers; a test that outlives its timeout
ends its worker (``timeout_method = "thread"``). With the scheduler of tests/conftest.py such a
test fails once, and every other test of its group and of the run still runs."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

HANGS = '''
import time
import pytest

@pytest.fixture(scope="module")
def shared():
    return 1

def test_g1(shared):
    pass

@pytest.mark.timeout(2)
def test_g2_hangs(shared):
    time.sleep(60)

def test_g3(shared):
    pass

@pytest.mark.timeout(2)
def test_alone_hangs():
    time.sleep(60)

def test_alone():
    pass
'''


def test_a_timed_out_test_fails_once_and_the_run_goes_on(tmp_path):
    shutil.copy(HERE / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_hangs.py").write_text(HANGS)
    (tmp_path / "pytest.ini").write_text("[pytest]\ntimeout = 240\ntimeout_method = thread\n")
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "2",
                        "--dist", "loadgroup", "-rfE"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=200)
    assert p.returncode == 1, p.stdout[-3000:] + p.stderr[-3000:]
    failed = sorted(re.findall(r"^FAILED (\S+)", p.stdout, re.M))
    assert failed == ["test_hangs.py::test_alone_hangs", "test_hangs.py::test_g2_hangs"], \
        p.stdout[-3000:]
    assert re.search(r"^2 failed, 3 passed in ", p.stdout, re.M), p.stdout[-3000:]
    assert "maximum crashed workers" not in p.stdout
