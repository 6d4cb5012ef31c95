"""Shared test helpers: the sample files and job, and the robomach CLI the bindings are compared with."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "samples"
BRACKET = SAMPLES / "jobs" / "bracket.toml"


def cli_path():
    """The robomach CLI: $ROBOMACH_CLI, else $CARGO_TARGET_DIR/debug/robomach (built by the
    `cargo test --workspace` step of `make test`), built here if it is missing."""
    env = os.environ.get("ROBOMACH_CLI")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    cli = target / "debug" / "robomach"
    if not cli.exists():
        subprocess.run(["cargo", "build", "-p", "robomach-postproc", "--bin", "robomach"], cwd=REPO, check=True)
    return cli


@pytest.fixture(scope="session")
def robomach_cli():
    """A function running the CLI: `run(*args, check=True)` -> CompletedProcess (text)."""
    cli = cli_path()

    def run(*args, check=True):
        r = subprocess.run([str(cli), "--quiet", *map(str, args)], capture_output=True, text=True, cwd=REPO)
        if check and r.returncode != 0:
            raise AssertionError(f"robomach {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
        return r

    return run


@pytest.fixture(scope="session")
def cli():
    """The path of the robomach CLI (see :func:`cli_path`)."""
    return cli_path()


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
