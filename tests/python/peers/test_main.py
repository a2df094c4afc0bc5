"""``python -m springbench sweep``: the CLI's flags, the CLI's sweep.csv (bytes, wall
columns aside), peers by name with their options."""

import csv
import subprocess
import sys

import pytest

from springbench import peers
from springbench.__main__ import ryu

FLAGS = ["--methods", "backward-euler,xpbd,symplectic-euler", "--iterations", "xpbd=1,20", "--dt", "0.01",
         "--stiffness", "1e3", "--horizon", "3"]


def table(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_sweep_csv_is_the_clis_byte_for_byte_but_wall_time(repo_root, tmp_path):
    subprocess.run([sys.executable, "-m", "springbench", "sweep", *FLAGS, "--out", str(tmp_path / "py")],
                   check=True, capture_output=True)
    subprocess.run(["cargo", "run", "--release", "-q", "--", "sweep", *FLAGS, "--no-charts", "--out", str(tmp_path / "cli")],
                   cwd=repo_root, check=True, capture_output=True)
    ours, cli = table(tmp_path / "py" / "sweep.csv"), table(tmp_path / "cli" / "sweep.csv")
    assert ours[0] == cli[0] and len(ours) == len(cli) == 1 + 2 + 2 + 1  # backward Euler: the study's 1, 5
    wall = [i for i, h in enumerate(cli[0]) if h.startswith(("wall", "cpu_"))]
    for a, b in zip(ours[1:], cli[1:]):
        assert [x for i, x in enumerate(a) if i not in wall] == [x for i, x in enumerate(b) if i not in wall]


@pytest.mark.parametrize("x,text", [(1000.0, "1000.0"), (9.939651761155097e-6, "9.939651761155097e-6"),
                                    (3.732e-5, "0.00003732"), (1e16, "1e16"), (-0.5, "-0.5"), (1e-7, "1e-7"),
                                    (0.1 + 0.2, "0.30000000000000004")])
def test_numbers_print_as_rusts_csv_writer(x, text):
    assert ryu(x) == text


@pytest.mark.skipif(not peers.available("pypbd-xpbd"), reason="pyPBD 2.2.2 not installed")
def test_peers_by_name_with_options(tmp_path):
    subprocess.run([sys.executable, "-m", "springbench", "sweep", "--methods", "xpbd,pypbd-xpbd",
                    "--iterations", "pypbd-xpbd=5,20", "--dt", "0.01", "--stiffness", "1e3", "--horizon", "1",
                    "--option", "pypbd-xpbd.substeps=2", "--out", str(tmp_path)], check=True, capture_output=True)
    rows = table(tmp_path / "sweep.csv")
    head = rows[0]
    assert head[-3:] == ["custom", "peer", "precision"]
    got = [(r[0], r[1], r[-3], r[-2], r[-1]) for r in rows[1:]]
    assert got == [("xpbd", n, "false", "", "float64") for n in ("1", "20", "50")] + [  # the study's counts
        ("pypbd-xpbd", n, "true", "pyPBD 2.2.2", "float64") for n in ("5", "20")
    ]


def test_bad_flags_exit_2_with_the_message():
    r = subprocess.run([sys.executable, "-m", "springbench", "sweep", "--option", "nodot=3"], capture_output=True, text=True)
    assert r.returncode == 2 and "METHOD.NAME=VALUE" in r.stderr
    r = subprocess.run([sys.executable, "-m", "springbench", "sweep", "--methods", "xpbd", "--option", "xpbd.substeps=3"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not a peer method" in r.stderr
