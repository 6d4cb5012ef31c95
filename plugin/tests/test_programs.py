"""robomach.read_program / Program: the same reads, rewrites and writes as `robomach rewrite`."""

import re
import shutil

import numpy as np
import pytest

import robomach
from conftest import SAMPLES

DIALECT_SAMPLES = [
    ("inform/POCKET.JBI", "Inform"),
    ("krl/POCKET_MILL.src", "Krl"),
    ("rapid/PocketMill.mod", "Rapid"),
    ("fanuc/POCKET_FINISH.LS", "FanucLs"),
    ("gcode/bracket-finish.nc", "Gcode"),
    ("apt/bracket-5axis.cl", "AptCldata"),
]


def relative(path):
    """The sample's path relative to the repository (the CLI runs there)."""
    return path.relative_to(SAMPLES.parent)


@pytest.mark.parametrize("rel,dialect", DIALECT_SAMPLES)
def test_feed_scale_rewrite_is_byte_identical_to_the_cli(rel, dialect, tmp_path, robomach_cli):
    src = relative(SAMPLES / rel)
    out = tmp_path / "cli"
    robomach_cli("rewrite", src, "--feed-scale", "0.8", "-o", out)
    program = robomach.read_program(SAMPLES / rel)
    assert program.dialect == dialect
    files = program.rewrite(feed_scale=0.8)
    assert sorted(name for name, _ in files) == sorted(p.name for p in out.iterdir())
    for name, text in files:
        assert text.encode("utf-8") == (out / name).read_bytes(), name
    # the rewrite changed something, and writing it gives the same files as the CLI
    assert any(text != original for (_, text), original in zip(files, program.texts))
    written = program.write(files, out=tmp_path / "py")
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == sorted(p.name for p in out.iterdir())
    for path, changed, backup in written:
        assert backup is None
        assert open(path, "rb").read() == (out / path.name).read_bytes()
    assert any(changed for _, changed, _ in written)


@pytest.mark.parametrize("rel,dialect", DIALECT_SAMPLES)
def test_motion_arrays(rel, dialect):
    p = robomach.read_program(SAMPLES / rel)
    m = p.motion_count
    assert m == len(p) > 0
    assert p.positions.shape == (m, 3) and p.tool_axes.shape == (m, 3) and p.joints.shape == (m, 6)
    assert p.feeds.shape == (m,) and p.kinds.shape == (m,) and p.lines.shape == (m,)
    cartesian = np.isfinite(p.positions).all(axis=1)
    # every motion has either a Cartesian target or joints, never both
    assert np.array_equal(cartesian, ~np.isfinite(p.joints).all(axis=1))
    assert np.allclose(np.linalg.norm(p.tool_axes[cartesian], axis=1), 1.0)
    assert set(p.kinds) <= {"rapid", "joint", "linear", "circular", "spline", "helical"}
    cutting = np.isin(p.kinds, ["linear", "circular", "helical", "spline"]) & np.isfinite(p.feeds)
    assert cutting.any() and (p.feeds[cutting] > 0).all()
    assert (p.lines >= 1).all() and (p.file_indices >= 0).all() and (p.file_indices < len(p.files)).all()
    assert p.files[0][0].endswith(rel.split("/")[-1]) and p.files[0][1] is not None
    assert "dialect=" in repr(p)


def test_a_cartesian_sample_in_mm_is_read_in_m():
    p = robomach.read_program(SAMPLES / "gcode/bracket-finish.nc")
    pos = p.positions[np.isfinite(p.positions).all(axis=1)]
    # a 200 x 120 mm plate: metres, not millimetres
    assert 0.05 < np.ptp(pos[:, 0]) < 0.5
    assert np.isfinite(p.feeds).any() and np.nanmax(p.feeds) < 2.0  # m/s


def test_syntax_error_keeps_the_cli_place(tmp_path, robomach_cli):
    bad = tmp_path / "bad.nc"
    bad.write_text("G21 G90\nG0 X0 Y0 Z5\nG1 X10 Y? F600\n")
    cli = robomach_cli("rewrite", bad, "--feed-scale", "0.8", "-o", tmp_path / "out", check=False)
    assert cli.returncode != 0
    first = next(ln for ln in cli.stderr.splitlines() if ": error:" in ln)
    file, line, column = re.match(r"^(.*):(\d+):(\d+): error:", first).groups()
    with pytest.raises(robomach.InputFileError) as e:
        robomach.read_program(bad)
    assert (e.value.file, e.value.line, e.value.column) == (file, int(line), int(column))
    assert str(e.value).strip() == cli.stderr.strip()
    assert e.value.diagnostics and e.value.diagnostics[0]["severity"] == "error"


def test_unknown_files_and_missing_files_name_the_file(tmp_path):
    with pytest.raises(robomach.InputFileError, match="unknown program type") as e:
        robomach.read_program(tmp_path / "part.docx")
    assert e.value.file.endswith("part.docx")
    with pytest.raises(robomach.InputFileError, match="cannot read"):
        robomach.read_program(tmp_path / "missing.nc")


def test_options_dict_and_job_file():
    main = SAMPLES / "inform/MAIN.JBI"
    with pytest.raises(robomach.InputFileError, match="PULSE"):
        robomach.read_program(main)
    p = robomach.read_program(main, {"inform_pulses_per_degree": [1000.0] * 6})
    assert len(p.files) == 3 and np.isfinite(p.joints).all(axis=1).any()
    with pytest.raises(ValueError, match="unknown key"):
        robomach.read_program(main, {"pulses": 1})
    with pytest.raises(ValueError, match="inform_speed_unit"):
        robomach.read_program(main, {"inform_speed_unit": "ips"})
    job = robomach.read_program(SAMPLES / "gcode/bracket-finish.nc", SAMPLES / "jobs/bracket.toml")
    assert job.motion_count == robomach.read_program(SAMPLES / "gcode/bracket-finish.nc").motion_count


def test_placement_with_a_job_is_the_cli_output(tmp_path, robomach_cli):
    src = relative(SAMPLES / "gcode/bracket-finish.nc")
    job = relative(SAMPLES / "jobs/bracket.toml")
    out = tmp_path / "cli"
    robomach_cli("rewrite", src, "--job", job, "--placement-mm", "30,-20,20", "--rotation-deg", "5", "-o", out)
    files = robomach.read_program(SAMPLES / "gcode/bracket-finish.nc").rewrite(
        placement_mm=(30, -20, 20), rotation_deg=5, job=SAMPLES / "jobs/bracket.toml"
    )
    for name, text in files:
        assert text.encode() == (out / name).read_bytes()


def test_motion_and_line_ranges_and_fixed_feed(tmp_path, robomach_cli):
    src = relative(SAMPLES / "krl/POCKET_MILL.src")
    out = tmp_path / "cli"
    robomach_cli("rewrite", src, "--feed-mm-min", "1500", "--motions", "3-8", "-o", out)
    p = robomach.read_program(SAMPLES / "krl/POCKET_MILL.src")
    for motions in ("3-8", (3, 8)):
        for name, text in p.rewrite(feed_mm_min=1500, motions=motions):
            assert text.encode() == (out / name).read_bytes()
    with pytest.raises(ValueError, match="expected one of them"):
        p.rewrite(feed_scale=0.5, feed_mm_min=100)
    with pytest.raises(ValueError, match="FIRST-LAST"):
        p.rewrite(feed_scale=0.5, motions="8-3")
    with pytest.raises(ValueError, match="--feed-scale"):
        p.rewrite(feed_scale=-1)
    with pytest.raises(robomach.RobomachError, match="placement"):
        p.rewrite(placement_mm=(1, 2, 3))  # needs the job


def test_paging_is_the_cli_output(tmp_path, robomach_cli):
    src = relative(SAMPLES / "gcode/bracket-finish.nc")
    out = tmp_path / "cli"
    # 20 lines: the main program's 14 plus robomach's 3-line header fit, the subprograms page
    robomach_cli("rewrite", src, "--max-lines-per-page", "20", "-o", out)
    files = robomach.read_program(SAMPLES / "gcode/bracket-finish.nc").rewrite(max_lines_per_page=20)
    assert len(files) > 1
    assert sorted(n for n, _ in files) == sorted(p.name for p in out.iterdir())
    for name, text in files:
        assert text.encode() == (out / name).read_bytes()


def test_write_policy(tmp_path):
    work = tmp_path / "work"
    shutil.copytree(SAMPLES / "krl", work)
    src = work / "POCKET_MILL.src"
    original = src.read_bytes()
    p = robomach.read_program(src)
    files = p.rewrite(feed_scale=0.5)
    with pytest.raises(ValueError, match="expected out"):
        p.write(files)
    with pytest.raises(ValueError, match="one of them"):
        p.write(files, out=tmp_path / "o", in_place=True)
    with pytest.raises(robomach.RobomachError, match="is a file of the program"):
        p.write(files, out=work)
    assert src.read_bytes() == original
    written = p.write(files, in_place=True)
    # only the changed file is written, after its backup
    assert [(path, changed) for path, changed, _ in written] == [(src, True)]
    backup = written[0][2]
    assert str(backup) == str(src) + ".bak" and backup.read_bytes() == original
    assert src.read_bytes() == dict(files)["POCKET_MILL.src"].encode()
    again = robomach.read_program(src).rewrite(feed_scale=1.0)
    assert robomach.read_program(src).write(again, in_place=True) == []  # nothing changed


def test_program_name_and_header_are_the_cli_output(tmp_path, robomach_cli):
    src = relative(SAMPLES / "krl/POCKET_MILL.src")
    out = tmp_path / "cli"
    robomach_cli("rewrite", src, "--feed-scale", "0.9", "--program-name", "POCKET_2", "-o", out)
    files = robomach.read_program(SAMPLES / "krl/POCKET_MILL.src").rewrite(feed_scale=0.9, program_name="POCKET_2")
    # with a byte copy of the $config.dat the program reads, so that the folder reads back alone
    names = ["$config.dat", "POCKET_2.dat", "POCKET_2.src"]
    assert sorted(n for n, _ in files) == sorted(p.name for p in out.iterdir()) == names
    assert (out / "$config.dat").read_bytes() == (SAMPLES / "krl/$config.dat").read_bytes()
    for name, text in files:
        assert text.encode() == (out / name).read_bytes()
    src_text = dict(files)["POCKET_2.src"]
    assert "DEF POCKET_2(" in src_text and "; robomach " in src_text
    with pytest.raises(robomach.RobomachError, match="--program-name"):
        robomach.read_program(SAMPLES / "krl/POCKET_MILL.src").rewrite(feed_scale=0.9, program_name="1bad")
