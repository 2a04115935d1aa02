import numpy as np
import pytest

from apt_design.io import make_log


@pytest.fixture
def siso_log():
    t = np.arange(200) * 1e-4
    return make_log(t, u=np.sin(2 * np.pi * 50 * t), y=20 * np.sin(2 * np.pi * 50 * t + 0.1),
                    meta={"device": "fsm", "excitation": "sine"})


@pytest.fixture
def write_csv(tmp_path):
    """Write raw CSV text to a file and return its path."""

    def _w(text, name="bad.csv"):
        p = tmp_path / name
        p.write_text(text)
        return p

    return _w


@pytest.fixture
def write_npz(tmp_path):
    def _w(name="bad.npz", **cols):
        p = tmp_path / name
        np.savez(p, **cols)
        return p

    return _w


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    # as the commands do (apt_design.threads): small dense problems run faster on one BLAS thread
    from apt_design.threads import limit_blas_threads

    limit_blas_threads()


def _shares_a_module_fixture(item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    defs = getattr(info, "name2fixturedefs", {}) if info is not None else {}
    return any(d.scope in ("module", "class") for fds in defs.values() for d in fds)


def pytest_collection_modifyitems(config, items):
    """Scheduling for ``make test`` (``--dist loadgroup``): the tests of a module that share a module-scoped
    fixture (a recipe run, a sweep of plants) go to one worker together, every other test on its own to
    whichever worker is free. Order: the tests marked slow, then those groups, then the rest: the long work
    starts first and the short tests fill in at the end. (With ``--dist loadfile`` one worker ran a 600-s
    module of short tests at the end while the other idled.)"""
    grouped = set()
    for item in items:
        if _shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
            grouped.add(item.nodeid)

    def rank(item):
        return 0 if item.get_closest_marker("slow") else 1 if item.nodeid in grouped else 2
    items.sort(key=rank)  # stable: collection order within each rank
