"""Shared fixtures of the job tests: the sample job, and the robomach CLI binary to compare with."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BRACKET = REPO / "samples" / "jobs" / "bracket.toml"


def _target_dir():
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


@pytest.fixture(scope="session")
def cli():
    """The robomach CLI: $ROBOMACH_CLI, else the debug binary of the target dir (built by
    `make test`'s cargo step; built here when missing)."""
    env = os.environ.get("ROBOMACH_CLI")
    if env:
        return Path(env)
    exe = _target_dir() / "debug" / "robomach"
    if not exe.exists():
        subprocess.run(
            ["cargo", "build", "-p", "robomach-postproc", "--bin", "robomach"], cwd=REPO, check=True
        )
    return exe


def run_cli(cli, *args, check=True):
    r = subprocess.run([str(cli), "--quiet", *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"robomach {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


@pytest.fixture(scope="session")
def bracket_job():
    import robomach

    return robomach.Job.from_toml(BRACKET)


@pytest.fixture(scope="session")
def bracket_sim(bracket_job):
    import robomach

    return robomach.simulate(bracket_job)


@pytest.fixture(scope="session")
def cli_simulate_dir(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli-simulate")
    run_cli(cli, "simulate", BRACKET, "--out", out)
    return out
