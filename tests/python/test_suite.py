"""springbench.suite and `springbench suite --quick`: suite.json against its schema
(docs/suite.schema.json, validated by jsonschema), a Python method marked as a peer in
the JSON and the leaderboard, the hook for custom budgets, and the safe output folder."""

import json
import pathlib
import runpy
import subprocess
from typing import Any

import numpy as np
import pytest

import springbench as sb

REPO = pathlib.Path(__file__).resolve().parents[2]
SCHEMA = json.loads((REPO / "docs" / "suite.schema.json").read_text())


def validate(doc: Any) -> None:
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    jsonschema.validate(doc, SCHEMA, cls=jsonschema.Draft202012Validator)


EXAMPLE = REPO / "crates/py/examples/custom_method.py"
PySymplecticEuler = runpy.run_path(str(EXAMPLE))["PySymplecticEuler"]


class PeerStandIn(PySymplecticEuler):  # type: ignore[misc, valid-type]
    """A peer stand-in: the example's symplectic Euler in Python (bit for bit the
    built-in's), marked as a peer's method."""

    name = "py-symplectic"
    peer = "test-peer 0.0"


@pytest.fixture(scope="module")
def cli_quick(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("suite-cli")
    subprocess.run(["cargo", "run", "--release", "-q", "--", "suite", "--quick", "--out", str(out)],
                   cwd=REPO, check=True, capture_output=True)
    return out


def test_cli_quick_suite_matches_the_schema(cli_quick: pathlib.Path) -> None:
    doc = json.loads((cli_quick / "suite.json").read_text())
    validate(doc)
    assert doc["settings"]["quick"] is True
    assert [s["name"] for s in doc["scenes"]] == ["rope-k1e3", "rope-k1e6", "block", "icosphere"]
    assert doc["machine"]["runner"] == "springbench CLI" and doc["machine"]["cores"] >= 1
    html = (cli_quick / "leaderboard.html").read_text()
    assert html.count("<table") == len(doc["scenes"])
    manifest = json.loads((cli_quick / ".springbench-manifest.json").read_text())
    assert {"suite.json", "leaderboard.html"} <= set(manifest["files"])


def test_python_suite_marks_peers_and_writes_safely(tmp_path: pathlib.Path) -> None:
    methods = [
        "backward-euler",
        "symplectic-euler",
        {"label": "xpbd-custom", "peer": None, "budgets": [(2, "xpbd"), (40, "xpbd")]},
        PeerStandIn,
    ]
    doc = sb.suite(tmp_path, quick=True, methods=methods)
    validate(doc)
    assert doc == json.loads((tmp_path / "suite.json").read_text())
    assert doc["machine"]["peers"] == ["test-peer 0.0"]
    rope = doc["scenes"][0]
    by_name = {m["method"]: m for m in rope["methods"]}
    assert [b["iterations"] for b in by_name["backward-euler"]["budgets"]] == [1, 5]
    assert [b["iterations"] for b in by_name["xpbd-custom"]["budgets"]] == [2, 40]
    peer = by_name["py-symplectic"]
    assert peer["peer"] == "test-peer 0.0"
    # The Python symplectic Euler is the built-in one, so every measurement but the wall
    # time is the built-in's, on every scene.
    for scene in doc["scenes"]:
        rows = {m["method"]: m for m in scene["methods"]}
        mine, builtin = rows["py-symplectic"]["budgets"][0], rows["symplectic-euler"]["budgets"][0]
        for key in ("static_bias_max_m", "static_steps", "numerical_damping_mode1", "outcome", "critical"):
            assert mine[key] == builtin[key], (scene["name"], key)
    # More XPBD iterations, less static error.
    xb = by_name["xpbd-custom"]["budgets"]
    assert xb[1]["static_bias_max_m"] < xb[0]["static_bias_max_m"]
    html = (tmp_path / "leaderboard.html").read_text()
    assert 'class="peer"' in html and "test-peer 0.0" in html
    # A second run replaces its own files; a user's file of the same name is never replaced.
    sb.suite(tmp_path, quick=True, methods=["symplectic-euler"])
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "leaderboard.html").write_text("my notes")
    with pytest.raises(sb.OptionError, match="not a springbench suite output"):
        sb.suite(mine, quick=True, methods=["symplectic-euler"])
    assert (mine / "leaderboard.html").read_text() == "my notes"
    assert not (mine / "suite.json").exists()


def test_bad_methods_are_option_errors() -> None:
    with pytest.raises(sb.SpringbenchError, match="no-such-method"):
        sb.suite(None, quick=True, methods=["no-such-method"])
    with pytest.raises(sb.OptionError, match="label"):
        sb.suite(None, quick=True, methods=[{"budgets": []}])
