"""Shared test helpers: the sample files and the robomach CLI the bindings are compared with."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "samples"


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
