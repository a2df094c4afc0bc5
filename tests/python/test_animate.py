"""springbench.animate: the CLI's renderer through Python (same bytes for the same
arguments), its bad input as OptionError naming the argument, and the documented
matplotlib example of RunResult frames."""

import pathlib
import runpy
import subprocess

import pytest

import springbench as sb

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_animate_matches_the_cli_byte_for_byte(tmp_path: pathlib.Path) -> None:
    path = sb.animate(tmp_path / "py.gif", methods=["xpbd", "pbd"], iterations={"xpbd": [5]}, duration=0.4, fps=10,
                      width=320, height=120)
    assert path == str(tmp_path / "py.gif")
    data = pathlib.Path(path).read_bytes()
    assert data[:6] == b"GIF89a"
    subprocess.run(
        ["cargo", "run", "--release", "-q", "--", "animate", "--methods", "xpbd,pbd", "--iterations", "xpbd=5",
         "--duration", "0.4", "--fps", "10", "--size", "320x120", "--out", str(tmp_path / "cli.gif")],
        cwd=REPO, check=True, capture_output=True,
    )
    assert (tmp_path / "cli.gif").read_bytes() == data
    png = sb.animate(tmp_path / "a.png", methods=["backward-euler"], duration=0.3, fps=10, width=200, height=100)
    assert b"acTL" in pathlib.Path(png).read_bytes()


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"fps": 0}, "fps"),
        ({"fps": -1}, "fps"),
        ({"duration": 0}, "duration"),
        ({"duration": -2.0}, "duration"),
        ({"width": 0}, "width"),
        ({"height": -5}, "height"),
        ({"methods": ["nope"]}, "nope"),
        ({"format": "bmp"}, "format"),
    ],
)
def test_animate_refuses_bad_input(tmp_path: pathlib.Path, kwargs: dict, needle: str) -> None:
    with pytest.raises(sb.OptionError, match=needle):
        sb.animate(tmp_path / "x.gif", **kwargs)
    assert not (tmp_path / "x.gif").exists()


def test_animate_refuses_an_unwritable_path(tmp_path: pathlib.Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(sb.OptionError, match="cannot write there"):
        sb.animate(tmp_path / "file" / "x.gif", methods=["xpbd"], duration=0.1, fps=10, width=100, height=100)
    with pytest.raises(sb.OptionError, match="gif or .png"):
        sb.animate(tmp_path / "x.mp4")


def test_matplotlib_example_runs(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(REPO / "crates/py/examples/animate_matplotlib.py"))
    out = tmp_path / "xpbd-matplotlib.gif"
    assert out.read_bytes()[:6] == b"GIF89a"
