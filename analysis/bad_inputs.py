# ruff: noqa: E501 (the cases are shell command lines, one a line)
"""Bad inputs and faults against the command line, as a new user would try them: one markdown table.

Each case is a shell command run in a fresh folder holding ``in.mcap`` (a 20 s calm mission
with the ekf, written first) under a 6 GB address-space cap and a time limit. For each the
table gives the exit code, whether a traceback was printed, the last line of stderr and the
files left behind. ``--base DIR`` runs the cases against another checkout (its ``shipnav`` on
PYTHONPATH), for a before/after comparison. The commit, machine and date head the table.

Usage: ``python analysis/bad_inputs.py [--base DIR] [--only TEXT] [--timeout S]`` (about 5 min).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import provenance

SN = f"{sys.executable} -m shipnav.cli"
PY = sys.executable
TOML = "printf '{}' > s.toml; "


def _sim(toml: str, extra: str = "--duration 3") -> str:
    return TOML.format(toml) + f"{SN} simulate --scenario s.toml {extra} -o r.mcap"


_JPEG = (
    "import cv2,numpy as np; ok,b=cv2.imencode('.jpg', (np.random.default_rng(0).random((200,200))*255).astype(np.uint8)); b=b.tobytes()"
)
CASES: list[tuple[str, str, str]] = [
    # 3: mistakes found late, or left as debris
    ("3", "simulate --summary nodir/s.json", f"{SN} simulate --scenario calm --duration 3 -o r.mcap --summary nodir/s.json"),
    ("3", "simulate rerun after that", f"{SN} simulate --scenario calm --duration 3 -o r.mcap --summary nodir/s.json; {SN} simulate --scenario calm --duration 3 -o r.mcap"),
    ("3", "simulate -o nodir/r.mcap", f"{SN} simulate --scenario calm --duration 3 -o nodir/r.mcap"),
    ("3", "simulate -o FOLDER", f"mkdir d; {SN} simulate --scenario calm --duration 3 -o d"),
    ("3", "simulate --summary FOLDER", f"mkdir d; {SN} simulate --scenario calm --duration 3 -o r.mcap --summary d"),
    ("3", "simulate --summary = -o", f"{SN} simulate --scenario calm --duration 3 -o r.mcap --summary r.mcap"),
    ("3", "simulate -o r.json (summary = log)", f"{SN} simulate --scenario calm --duration 3 -o r.json"),
    ("3", "simulate --summary = --scenario file", _sim("[scenario]\\nname = \"x\"\\n", "--duration 3 --summary s.toml --force")),
    ("3", "simulate --fly hover --summary s.json", f"{SN} simulate --fly hover --duration 1 -o r.mcap --summary s.json"),
    ("3", "estimate -o nodir/e.mcap", f"{SN} estimate in.mcap -e ekf -o nodir/e.mcap"),
    ("3", "estimate -o FOLDER", f"mkdir d; {SN} estimate in.mcap -e ekf -o d"),
    ("3", "estimate --topic gps=/imu/data, then rerun", f"{SN} estimate in.mcap -e ekf -o e.mcap --topic gps=/imu/data; {SN} estimate in.mcap -e ekf -o e.mcap"),
    ("3", "estimate --topic bogus=/x", f"{SN} estimate in.mcap -e ekf -o e.mcap --topic bogus=/x"),
    ("3", "estimate --rate inf", f"{SN} estimate in.mcap -e ekf -o e.mcap --rate inf"),
    ("3", "plot -o FILE", f"touch f; {SN} plot in.mcap -o f"),
    ("3", "plot -o FILE/sub", f"touch f; {SN} plot in.mcap -o f/p"),
    ("3", "export --tum FILE", f"touch f; {SN} export in.mcap --tum f"),
    ("3", "export --tum, a folder named truth_quad.tum inside", f"mkdir -p t/truth_quad.tum; {SN} export in.mcap --tum t"),
    ("3", "detect --annotate FILE", f"{PY} -c \"import cv2,numpy as np; cv2.imwrite('i.png', np.full((40,40),255,np.uint8))\"; touch f; {SN} detect i.png --tag-size 0.1 --annotate f"),
    ("3", "detect --annotate onto the input's folder", f"{PY} -c \"import cv2,numpy as np; cv2.imwrite('i.png', np.full((40,40),255,np.uint8))\"; {SN} detect i.png --tag-size 0.1 --annotate ."),
    ("3", "detect a/x.png b/x.png --annotate o", f"mkdir a b; {PY} -c \"import cv2,numpy as np; [cv2.imwrite(f'{{d}}/x.png', np.full((40,40),255,np.uint8)) for d in 'ab']\"; {SN} detect a/x.png b/x.png --tag-size 0.1 --annotate o"),
    # 5: resources
    ("5", "[imu] rate_hz = 1e9", _sim("[imu]\\nrate_hz = 1e9\\n")),
    ("5", "camera 100000 x 100000, rendered", _sim('[camera]\\nwidth_px = 100000\\nheight_px = 100000\\nvision = "rendered"\\n')),
    ("5", "physics_dt_s = 1e-9", _sim("[quadrotor]\\nphysics_dt_s = 1e-9\\n[inner_loop]\\nrate_hz = 200\\n")),
    ("5", "simulate --fly hover --duration 1e9", f"{SN} simulate --fly hover --duration 1e9 -o r.mcap"),
    ("5", "[gps] rate_hz = 1e7", _sim("[gps]\\nrate_hz = 1e7\\n")),
    ("5", "[camera] rate_hz = 1e6", _sim("[camera]\\nrate_hz = 1e6\\n")),
    ("5", "[sim] truth_rate_hz = 1e8", _sim("[sim]\\ntruth_rate_hz = 1e8\\n")),
    ("5", "[sim] wind_rate_hz = 1e8", _sim("[sim]\\nwind_rate_hz = 1e8\\n")),
    ("5", "[control] rates = 1e8", _sim("[control]\\nrelative_rate_hz = 1e8\\ninertial_rate_hz = 1e8\\n")),
    ("5", "[estimator.fgo] keyframe_rate_hz = 1e6", _sim("[estimator.fgo]\\nkeyframe_rate_hz = 1e6\\n", "--estimator fgo --duration 3")),
    ("5", "[estimator.fgo] lag_s = 1e6", _sim("[estimator.fgo]\\nlag_s = 1e6\\n", "--estimator fgo --duration 3")),
    ("5", "estimate --set batch_iterations=1e9", f"{SN} estimate in.mcap -e fgo-batch -o e.mcap --set estimator.fgo.batch_iterations=1000000000"),
    ("5", "detect a 30000 x 30000 PNG (0.9 MB)", f"{PY} -c \"import cv2,numpy as np; cv2.imwrite('big.png', np.zeros((30000,30000),np.uint8))\"; {SN} detect big.png --tag-size 0.1"),
    ("5", "[imu] rate_hz = 1e9 with beyond_limits", _sim("[scenario]\\nbeyond_limits = true\\n[imu]\\nrate_hz = 1e9\\n")),
    # 6: silent wrong answers
    ("6", "mass_kg = 1e30", _sim("[quadrotor]\\nmass_kg = 1e30\\n", "--estimator truth --duration 20")),
    ("6", "initial position under the sea", _sim("[initial]\\nposition_E_m = [-150.0, -120.0, -3.0]\\n", "--estimator truth --duration 5")),
    ("6", "simulate --estimator fgo-batch", f"{SN} simulate --scenario calm --estimator fgo-batch --duration 3 -o r.mcap"),
    ("6", "estimate --topic tag=/nope", f"{SN} estimate in.mcap -e ekf -o e.mcap --topic tag=/nope"),
    ("6", "estimate --topic gps=/nope", f"{SN} estimate in.mcap -e ekf -o e.mcap --topic gps=/nope"),
    ("6", "estimate -e truth", f"{SN} estimate in.mcap -e truth -o e.mcap"),
    ("6", "export --max-diff -1", f"{SN} export in.mcap --tum t --max-diff -1"),
    ("6", "export --max-diff nan", f"{SN} export in.mcap --tum t --max-diff nan"),
    ("6", "garbled JPEG (libjpeg warns, decodes)", f"{PY} -c \"{_JPEG}; open('g.jpg','wb').write(bytes(x ^ 0x55 if 400 < i < 500 else x for i, x in enumerate(b)))\"; {SN} detect g.jpg --tag-size 0.1"),
    ("6", "truncated PNG", f"{PY} -c \"import cv2,numpy as np; ok,b=cv2.imencode('.png', (np.random.default_rng(0).random((200,200))*255).astype(np.uint8)); open('g.png','wb').write(b.tobytes()[:len(b)//2])\"; {SN} detect g.png --tag-size 0.1"),
]  # fmt: skip
SETUP_FILES = {"in.mcap", "s.toml", "f", "d", "big.png", "g.jpg", "g.png", "i.png", "a", "b", "t"}


def _header() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"commit {provenance.commit()}, {platform.node()} ({os.cpu_count()} cores, load {load:.1f}), "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC"
    )


def _run(cmd: str, cwd: Path, env: dict[str, str], timeout: float) -> tuple[str, str]:
    p = subprocess.Popen(f"ulimit -v 6000000; {cmd}", shell=True, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)  # fmt: skip
    try:
        _, err = p.communicate(timeout=timeout)
        return str(p.returncode), err
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, 9)
        p.communicate()
        return f"killed after {timeout:g} s", ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, help="run against this checkout's shipnav (PYTHONPATH)")
    ap.add_argument("--only", default="", help="only the cases whose name contains this")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case (default 60)")
    args = ap.parse_args()
    env = dict(os.environ)
    if args.base:
        env["PYTHONPATH"] = str(args.base.resolve())
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        log = root / "in.mcap"
        _run(f"{SN} simulate --scenario calm --seed 1 --duration 20 -o {log}", root, env, 600)
        against = f"; shipnav from {args.base}" if args.base else f"; shipnav from commit {provenance.commit()}"
        print(f"# bad inputs: cases of {_header()}{against}\n")
        print("| class | case | exit | traceback | last line of stderr | left behind | s |")
        print("|---|---|---|---|---|---|---|")
        for i, (cls, name, cmd) in enumerate(CASES):
            if args.only not in name:
                continue
            d = root / f"case{i}"
            d.mkdir()
            shutil.copy(log, d / "in.mcap")
            t0 = time.perf_counter()
            code, err = _run(cmd, d, env, args.timeout)
            lines = [line for line in err.splitlines() if line.strip()]
            last = (lines[-1] if lines else "").replace("|", "\\|").replace(str(d) + "/", "")[:150]
            left = sorted(set(os.listdir(d)) - SETUP_FILES)
            tb = "yes" if "Traceback" in err else ""
            print(f"| {cls} | {name} | {code} | {tb} | {last} | {', '.join(left)} | {time.perf_counter() - t0:.0f} |", flush=True)


if __name__ == "__main__":
    main()
