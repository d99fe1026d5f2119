"""Pytest configuration: on MPI ranks other than 0 the report goes to a log file; the tests
marked ``slow`` run first."""

import os
import sys

from mpi4py import MPI

import pytest


def pytest_configure(config):
    comm = MPI.COMM_WORLD
    if comm.size > 1 and comm.rank > 0:
        log = open(f"/tmp/leuko-pytest-rank{comm.rank}.log", "w")  # noqa: SIM115
        sys.stdout = log
        reporter = config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter._tw._file = log


def pytest_collection_modifyitems(items):
    """The ``slow`` tests first (in their order), so that the two pytest-xdist processes of
    ./leuko test are not left with one long test each at the end (a stable sort: every
    process and rank collects the same order)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture
def comm():
    return MPI.COMM_WORLD


@pytest.fixture
def repo():
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
