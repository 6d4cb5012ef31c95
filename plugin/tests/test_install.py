"""installer/install.sh into a temporary venv and prefix: CLI, import, RoboDK post, SprutCAM hook, idempotence, uninstall.

Uses --profile dev (the builds `make test` has already made) and the interpreter running the
tests, so that nothing is rebuilt.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "installer" / "install.sh"
HERE = Path(__file__).resolve().parent

pytestmark = pytest.mark.install


def snapshot(root, dir_mtimes=True):
    """Every path under root: files with size and mtime, directories (with their mtime, which
    changes when an entry is added or removed, unless dir_mtimes is False)."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.lstat()
        if p.is_dir() and not p.is_symlink():
            out[str(p.relative_to(root))] = ("d", st.st_mtime_ns if dir_mtimes else None)
        else:
            out[str(p.relative_to(root))] = ("f", st.st_size, st.st_mtime_ns)
    return out


def run_install(*args, check=True):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run(["bash", str(INSTALL), "--profile", "dev", "--python", sys.executable, *args], capture_output=True, text=True, env=env)
    if check and r.returncode != 0:
        raise AssertionError(f"install.sh {' '.join(args)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def test_help_documents_every_option():
    r = subprocess.run(["bash", str(INSTALL), "--help"], capture_output=True, text=True, check=True)
    for opt in ("--prefix", "--venv", "--robodk-posts", "--sprutcam", "--profile", "--python", "--manifest", "--uninstall"):
        assert opt in r.stdout
    bad = subprocess.run(["bash", str(INSTALL), "--bogus"], capture_output=True, text=True)
    assert bad.returncode != 0 and "unknown option" in bad.stderr


def test_venv_install_idempotent_and_uninstall(tmp_path):
    venv, posts, sprut = tmp_path / "venv", tmp_path / "RoboDK" / "Posts", tmp_path / "sprutcam"
    posts.mkdir(parents=True)
    # the user's own files in the Posts folder: a vendor post and something else
    shutil.copy(HERE / "vendor_post_for_tests.py", posts / "Vendor_Test.py")
    (posts / "notes.txt").write_text("mine\n")
    before = snapshot(tmp_path, dir_mtimes=False)

    run_install("--venv", str(venv), "--robodk-posts", str(posts), "--sprutcam", str(sprut))
    manifest = venv / "share" / "robomach" / "install-manifest.txt"
    assert manifest.is_file()
    listed = [ln.split(" ", 2)[2] for ln in manifest.read_text().splitlines() if ln.startswith("file ")]
    assert str(venv / "bin" / "robomach") in listed and str(posts / "Robomach_Optimizing.py") in listed
    # --sprutcam: the real SprutCAM X hook and its README, byte for byte
    for name in ("RobomachPostRunner.cs", "README.md"):
        assert str(sprut / name) in listed
        assert (sprut / name).read_bytes() == (REPO / "installer" / "sprutcam" / name).read_bytes()
    assert sorted(p.name for p in sprut.iterdir()) == ["README.md", "RobomachPostRunner.cs"]
    assert str(posts / "Vendor_Test.py") not in listed and str(posts / "notes.txt") not in listed
    assert len(listed) == len(set(listed))

    cli = venv / "bin" / "robomach"
    version = subprocess.run([str(cli), "--version"], capture_output=True, text=True, check=True).stdout
    assert version.startswith("robomach ")
    materials = subprocess.run([str(cli), "materials"], capture_output=True, text=True, check=True).stdout
    assert "7075" in materials
    imp = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import robomach; print(robomach.__file__); print(robomach.Robot.preset('gp225').name)"],
        capture_output=True,
        text=True,
        check=True,
        env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"),
    ).stdout.splitlines()
    assert imp[0].startswith(str(venv)) and imp[1] == "Yaskawa Motoman GP225"

    # the RoboDK wrapper from the installed Posts folder, wrapping the user's vendor post; run by
    # this interpreter (which has robodk), importing robomach from the installed venv
    out_dir = tmp_path / "prog"
    out_dir.mkdir()
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", ROBOMACH_VENDOR_POST="Vendor_Test")
    env.pop("PYTHONPATH", None)
    post = subprocess.run([sys.executable, str(posts / "Robomach_Optimizing.py"), str(out_dir)], capture_output=True, text=True, env=env)
    assert post.returncode == 0, post.stderr
    assert f"from {venv}" in post.stdout and "SAVED:" in post.stdout
    program = (out_dir / "RMTEST.src").read_text().splitlines()
    assert program[0] == "DEF RMTEST ( )" and "$VEL.CP = 0.10000" in program and program[-1] == "END"
    shutil.rmtree(out_dir)

    # a second run changes nothing
    after_install = snapshot(tmp_path)
    r = run_install("--venv", str(venv), "--robodk-posts", str(posts), "--sprutcam", str(sprut))
    assert "up to date" in r.stdout
    assert snapshot(tmp_path) == after_install

    # a file the user adds to the venv survives the uninstall (and so does its directory)
    user_file = venv / "user-notes.txt"
    user_file.write_text("keep me\n")
    run_install("--venv", str(venv), "--uninstall")
    assert user_file.read_text() == "keep me\n"
    assert not (sprut / "RobomachPostRunner.cs").exists() and not sprut.exists()
    user_file.unlink()
    venv.rmdir()  # nothing else is left of the venv
    assert snapshot(tmp_path, dir_mtimes=False) == before


def test_prefix_install_and_uninstall(tmp_path):
    prefix = tmp_path / "opt" / "robomach"
    before = snapshot(tmp_path, dir_mtimes=False)
    run_install("--prefix", str(prefix))
    cli = prefix / "bin" / "robomach"
    assert subprocess.run([str(cli), "--version"], capture_output=True, text=True, check=True).stdout.startswith("robomach ")
    site = [p for p in prefix.rglob("site-packages")]
    assert len(site) == 1
    imp = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(site[0])!r}); import robomach; print(robomach.__file__)"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert imp.stdout.startswith(str(prefix))
    # an adapter file that is not ours is never overwritten
    posts = tmp_path / "posts"
    posts.mkdir()
    (posts / "Robomach_Optimizing.py").write_text("# the user's own\n")
    r = run_install("--prefix", str(prefix), "--robodk-posts", str(posts), check=False)
    assert r.returncode != 0 and "exists" in r.stderr
    assert (posts / "Robomach_Optimizing.py").read_text() == "# the user's own\n"
    shutil.rmtree(posts)
    run_install("--prefix", str(prefix), "--uninstall")
    assert snapshot(tmp_path, dir_mtimes=False) == before
