"""Output paths are checked before any work starts; a failed command leaves nothing that blocks its rerun.

Each case is one command line with an output that cannot be written as asked: it must exit 2
with one line naming the path, without a traceback, and leave the folder as it was.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from shipnav.cli import main
from shipnav.io.mcap_log import read_records
from shipnav.records import NavEstimate


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


# (name, setup: files and folders to create, argv with {log}, text the error must hold)
CASES = [
    (
        "simulate --summary in a missing folder",
        [],
        ["simulate", "--fly", "hover", "--duration", "0.1", "-o", "r.mcap", "--summary", "nodir/s.json"],
        "--summary",
    ),
    (
        "simulate mission --summary in a missing folder",
        [],
        ["simulate", "--duration", "0.1", "-o", "r.mcap", "--summary", "nodir/s.json"],
        "nodir",
    ),
    ("simulate --summary is a folder", ["d/"], ["simulate", "--duration", "0.1", "-o", "r.mcap", "--summary", "d"], "is a folder"),
    ("simulate --summary under a file", ["f"], ["simulate", "--duration", "0.1", "-o", "r.mcap", "--summary", "f/s.json"], "is a file"),
    ("simulate --summary equals -o", [], ["simulate", "--duration", "0.1", "-o", "r.mcap", "--summary", "r.mcap"], "both -o and --summary"),
    ("simulate -o is a folder", ["d/"], ["simulate", "--duration", "0.1", "-o", "d"], "is a folder"),
    ("simulate -o under a file", ["f"], ["simulate", "--duration", "0.1", "-o", "f/r.mcap"], "is a file"),
    ("simulate summary exists", ["r.json"], ["simulate", "--duration", "0.1", "-o", "r.mcap"], "--force"),
    ("simulate --estimator fgo-batch", [], ["simulate", "--estimator", "fgo-batch", "--duration", "0.1", "-o", "r.mcap"], "offline only"),
    ("estimate -o is a folder", ["d/"], ["estimate", "{log}", "-e", "ekf", "-o", "d"], "is a folder"),
    ("estimate -o under a file", ["f"], ["estimate", "{log}", "-e", "ekf", "-o", "f/e.mcap"], "is a file"),
    ("estimate -o in a missing folder", [], ["estimate", "{log}", "-e", "ekf", "-o", "nodir/e.mcap"], "does not exist"),
    ("estimate --rate inf", [], ["estimate", "{log}", "-e", "ekf", "-o", "e.mcap", "--rate", "inf"], "--rate"),
    (
        "estimate --topic gps=/imu/data",
        [],
        ["estimate", "{log}", "-e", "ekf", "-o", "e.mcap", "--topic", "gps=/imu/data"],
        "expected sensor_msgs/msg/NavSatFix",
    ),
    ("estimate --topic tag=/nope", [], ["estimate", "{log}", "-e", "ekf", "-o", "e.mcap", "--topic", "tag=/nope"], "no topic /nope"),
    (
        "estimate --topic bogus=/imu/data",
        [],
        ["estimate", "{log}", "-e", "ekf", "-o", "e.mcap", "--topic", "bogus=/imu/data"],
        "unknown role",
    ),
    ("plot -o is a file", ["f"], ["plot", "{log}", "-o", "f"], "is a file"),
    ("plot -o under a file", ["f"], ["plot", "{log}", "-o", "f/p"], "is a file"),
    ("plot -o in a missing folder", [], ["plot", "{log}", "-o", "nodir/p"], "does not exist"),
    ("export --tum is a file", ["f"], ["export", "{log}", "--tum", "f"], "is a file"),
    ("export --tum under a file", ["f"], ["export", "{log}", "--tum", "f/t"], "is a file"),
    ("export --max-diff -1", [], ["export", "{log}", "--tum", "t", "--max-diff", "-1"], "--max-diff"),
    ("export --max-diff nan", [], ["export", "{log}", "--tum", "t", "--max-diff", "nan"], "--max-diff"),
    ("detect --annotate is a file", ["f"], ["detect", "{image}", "--tag-size", "0.1", "--annotate", "f"], "is a file"),
    ("detect --tag-size -1", [], ["detect", "{image}", "--tag-size", "-1"], "--tag-size"),
]


@pytest.mark.parametrize(("name", "setup", "argv", "needle"), CASES, ids=[c[0] for c in CASES])
def test_bad_output_is_refused_up_front(name, setup, argv, needle, small_log, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for item in setup:
        if item.endswith("/"):
            (tmp_path / item).mkdir()
        else:
            (tmp_path / item).write_text("keep me\n")
    image = tmp_path / "img.png"
    import cv2
    import numpy as np

    cv2.imwrite(str(image), np.full((40, 40), 255, np.uint8))
    before = _files(tmp_path)
    argv = [a.format(log=small_log, image=image) for a in argv]
    assert main(argv) == 2
    _one_line_error(capsys, needle)
    assert _files(tmp_path) == before, "a refused command changed the folder"
    for item in setup:
        if not item.endswith("/"):
            assert (tmp_path / item).read_text() == "keep me\n"


def test_estimate_failure_leaves_nothing_that_blocks_the_rerun(small_log, tmp_path, capsys) -> None:
    out = tmp_path / "e.mcap"
    assert main(["estimate", str(small_log), "-e", "ekf", "-o", str(out), "--topic", "gps=/imu/data", "--no-progress"]) == 2
    capsys.readouterr()
    assert not out.exists() and not Path(str(out) + ".partial").exists()
    assert main(["estimate", str(small_log), "-e", "ekf", "-o", str(out), "--no-progress"]) == 0
    assert any(isinstance(r, NavEstimate) for r in read_records(out))
    assert sorted(os.listdir(tmp_path)) == ["e.mcap"]  # no lock file left


def test_estimate_mid_run_error_removes_its_output(small_log, tmp_path, capsys, monkeypatch) -> None:
    """An error raised while estimating (here: the estimator rejects a record) removes the output it had begun."""
    from shipnav.errors import EstimatorError
    from shipnav.estimation import ekf

    def boom(self, record):
        raise EstimatorError("injected failure")

    monkeypatch.setattr(ekf.EkfEstimator, "process", boom)
    out = tmp_path / "e.mcap"
    assert main(["estimate", str(small_log), "-e", "ekf", "-o", str(out), "--no-progress"]) == 2
    _one_line_error(capsys, "injected failure")
    assert os.listdir(tmp_path) == []


def test_simulate_rerun_after_a_refused_summary(tmp_path, capsys) -> None:
    """The issue's case: --summary in a missing folder used to fly the mission, keep the log and refuse the rerun."""
    log = tmp_path / "r.mcap"
    argv = ["simulate", "--scenario", "calm", "--estimator", "truth", "--duration", "0.5", "-o", str(log)]
    assert main([*argv, "--summary", str(tmp_path / "nodir" / "s.json")]) == 2
    capsys.readouterr()
    assert os.listdir(tmp_path) == []
    assert main([*argv, "--summary", str(tmp_path / "s.json")]) == 0
    assert sorted(os.listdir(tmp_path)) == ["r.mcap", "s.json"]


def test_more_outputs_that_would_clobber(small_log, tmp_path, capsys, monkeypatch) -> None:
    """Outputs onto an input, two outputs of one name, a folder in the way of an output file."""
    import cv2
    import numpy as np

    monkeypatch.chdir(tmp_path)
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        cv2.imwrite(str(tmp_path / sub / "x.png"), np.full((40, 40), 255, np.uint8))
    (tmp_path / "s.toml").write_text('[scenario]\nname = "mine"\n')
    (tmp_path / "t" / "truth_quad.tum").mkdir(parents=True)
    (tmp_path / "p" / "fig4_trajectories.png").mkdir(parents=True)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    cases = [
        (["detect", "a/x.png", "--tag-size", "0.1", "--annotate", "a"], "would overwrite an input"),
        (["detect", "a/x.png", "b/x.png", "--tag-size", "0.1", "--annotate", "out"], "is also a/x.png's"),
        (["simulate", "--scenario", "s.toml", "--duration", "0.1", "-o", "r.mcap", "--summary", "s.toml", "--force"], "--scenario file"),
        (["simulate", "--scenario", "s.toml", "--duration", "0.1", "-o", "s.toml", "--force"], "--scenario file"),
        (["estimate", str(small_log), "-e", "ekf", "-o", "s.toml", "--scenario", "s.toml", "--force"], "--scenario file"),
        (["estimate", str(small_log), "-e", "truth", "-o", "e.mcap"], "reads the truth"),
        (["export", str(small_log), "--tum", "t"], "is a folder, in the way"),
        (["plot", str(small_log), "-o", "p"], "is a folder, in the way"),
    ]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        _one_line_error(capsys, needle)
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before
    assert not (tmp_path / "out").exists()


def test_a_run_holding_the_name_refuses_a_second_estimate(small_log, tmp_path, capsys) -> None:
    """The lock of simulate (tests/cli/test_concurrent_runs.py) holds for estimate too."""
    from shipnav.commands._outputs import owned

    out = tmp_path / "e.mcap"
    with owned([out]):
        assert main(["estimate", str(small_log), "-e", "ekf", "-o", str(out), "--force", "--no-progress"]) == 2
        _one_line_error(capsys, f"another run (pid {os.getpid()})")
        assert not out.exists()
    assert os.listdir(tmp_path) == []
    assert main(["estimate", str(small_log), "-e", "ekf", "-o", str(out), "--no-progress"]) == 0


def test_a_run_holding_the_name_refuses_convert_export_plot_and_compare(small_log, tmp_path, capsys) -> None:
    """Every command that writes an output takes the same lock: a second run onto a held name is refused, nothing written."""
    from shipnav.commands._outputs import owned

    work = tmp_path / "w"
    work.mkdir()
    cases = [
        (work / "c.mcap", ["convert", str(small_log), "-o", str(work / "c.mcap")]),
        (work / "tum", ["export", str(small_log), "--tum", str(work / "tum")]),
        (work / "fig", ["plot", str(small_log), "-o", str(work / "fig")]),
        (work / "cmp", ["compare", str(small_log), "--estimators", "ekf", "--out", str(work / "cmp"), "--no-plots"]),
    ]
    for out, argv in cases:
        with owned([out]):
            assert main(argv) == 2, argv
            _one_line_error(capsys, f"another run (pid {os.getpid()})")
        assert os.listdir(work) == [], argv
