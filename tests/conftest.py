"""Shared fixtures, and the numba kernels compiled once as their own step."""

from __future__ import annotations

import time

import pytest

from magguide import default_params, default_topology


def pytest_sessionstart(session):
    """Compile (or load from the cache) every engine kernel before the first test, so no
    single test carries the compile time (about 45 s on a fresh cache, 0.2 s cached)."""
    from magguide.sim._kernels import compile_ride_kernels
    from magguide.sim.simulation import warm_up

    start = time.perf_counter()
    warm_up()
    compile_ride_kernels()
    elapsed = time.perf_counter() - start
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(f"numba kernels compiled or loaded from the cache in {elapsed:.1f} s")


@pytest.fixture(scope="session")
def params():
    return default_params()


@pytest.fixture(scope="session")
def topology(params):
    return default_topology(params.geometry)


@pytest.fixture
def cli(capsys):
    """Run ``magguide`` in this process: ``cli(*args)`` gives (exit code, stdout, stderr);
    the arguments may be paths or numbers (passed as text)."""
    from magguide.cli import main

    def run(*args):
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err

    return run
