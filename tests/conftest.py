"""Session set-up shared by the test modules."""

from __future__ import annotations

import pytest


def pytest_sessionstart(session):
    """Import open3d once, in the main thread, before any test starts a worker thread.

    open3d imports dash, which registers a pytest plugin, so pytest rewrites the asserts of all
    of dash's modules on import. Done in a Qt worker thread while the test's main thread spins
    the event loop, that took minutes; done here it takes a few seconds, once.
    """
    try:
        import open3d  # noqa: F401
    except Exception:  # geometry3d reports a missing open3d itself
        pass


@pytest.fixture(autouse=True)
def _workbench_config_dir(tmp_path_factory, monkeypatch):
    """The desktop window's settings (recent files) go to a folder of the test run, never to
    the user's configuration."""
    monkeypatch.setenv("WORKBENCH_CONFIG_DIR", str(tmp_path_factory.mktemp("config")))
