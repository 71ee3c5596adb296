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


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``), the tests that share a module-scoped fixture of
    their own module run on one worker, so that the fixture (a study run, a server, an installed
    wheel) is still made once; every other test goes to whichever worker is free."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        module = item.module.__name__ if getattr(item, "module", None) else None
        shared = any(d.scope == "module" and getattr(d.func, "__module__", None) == module
                     for defs in info.name2fixturedefs.values() for d in defs)
        if shared:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


@pytest.hookimpl(optionalhook=True)      # a hook of pytest-xdist: a run without it (-p no:xdist)
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadgroup`` that counts a test whose worker died (a per-test timeout ends the
    worker: ``timeout_method = "thread"``) as failed once. pytest-xdist's own group scheduler
    gives the unfinished group back with that test still pending, so the next worker runs it
    again, until the restarts run out and the whole run stops."""
    if config.getvalue("dist") != "loadgroup":
        return None
    from xdist.scheduler import LoadGroupScheduling

    class OnceOnCrash(LoadGroupScheduling):
        def remove_node(self, node):
            crashed = None
            for unit in self.assigned_work.get(node, {}).values():
                crashed = next((nodeid for nodeid, done in unit.items() if not done), None)
                if crashed is not None:
                    unit[crashed] = True      # reported as failed by the caller, never re-run
                    break
            super().remove_node(node)
            if crashed is not None and crashed.rfind("@") > crashed.rfind("]"):
                crashed = crashed.rsplit("@", 1)[0]     # the test's own id, less "@group"
            return crashed

    return OnceOnCrash(config, log)
