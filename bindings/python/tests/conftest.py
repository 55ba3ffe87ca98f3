"""Shared fixtures: the CLI binary (built by `cargo build --release`) and a walker."""

import os
import pathlib
import shutil

import pytest

import stepwise

ROOT = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def cli():
    """Path of the `stepwise` binary; the CLI comparisons skip without it."""
    exe = os.environ.get("STEPWISE_CLI") or str(ROOT / "target" / "release" / "stepwise")
    if not os.path.exists(exe):
        exe = shutil.which("stepwise")
    if not exe:
        pytest.skip("no stepwise binary (cargo build --release, or set STEPWISE_CLI)")
    return exe


@pytest.fixture(scope="session")
def walker():
    return stepwise.CompassGait()
