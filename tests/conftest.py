"""Pytest configuration: on MPI ranks other than 0 the report goes to a log file."""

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


@pytest.fixture
def comm():
    return MPI.COMM_WORLD


@pytest.fixture
def repo():
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
