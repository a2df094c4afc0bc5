"""springbench.sweep runs the core's sweep: the study's grid by default, the CSV's
columns as dict keys, the same numbers as the CLI's sweep.csv."""

import csv
import math
import subprocess

import pytest

import springbench as sb

SMALL = dict(
    methods=["backward-euler", "xpbd", "symplectic-euler"],
    iterations={"xpbd": [1, 20]},
    time_steps=[0.01],
    stiffnesses=[1e3],
    horizon=5.0,
    reference_window=2.0,
)


def test_small_sweep_matches_the_cli(repo_root, tmp_path):
    rows = sb.sweep(**SMALL, jobs=2)
    out = tmp_path / "cli"
    subprocess.run(
        ["cargo", "run", "--release", "-q", "--", "sweep", "--methods", "backward-euler,xpbd,symplectic-euler",
         "--iterations", "xpbd=1,20", "--dt", "0.01", "--stiffness", "1e3", "--horizon", "5",
         "--reference-window", "2", "--out", str(out)],
        cwd=repo_root, check=True, capture_output=True,
    )
    with open(out / "sweep.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(rows) == len(table) == 2 + 2 + 1
    for row, line in zip(rows, table):
        assert list(row.keys()) == list(line.keys())
        for key, value in row.items():
            if key.startswith("wall") or key.startswith("cpu_"):
                continue
            if value is None or (isinstance(value, float) and math.isnan(value)):
                assert line[key] == "", key
            elif isinstance(value, float):
                assert value == float(line[key]), key
            else:
                assert str(value) == line[key], key


def test_every_grid_field_is_an_argument_and_a_sweep_file_is_its_keys(repo_root, tmp_path):
    import inspect

    tomllib = pytest.importorskip("tomllib")  # Python 3.11+ (tomli before)

    # The grid's fields come from core's one list; each is an argument of sweep.
    assert "blow_up_factor" in sb.GRID_FIELDS and "scenes" in sb.GRID_FIELDS
    for f in (sb._core.sweep, sb.sweep):
        params = inspect.signature(f).parameters
        assert set(sb.GRID_FIELDS) <= set(params), set(sb.GRID_FIELDS) - set(params)
    text = "\n".join([
        "methods = ['symplectic-euler', 'xpbd']",
        "iterations = { xpbd = [5] }",
        "time_steps = [0.01]",
        "stiffnesses = [1e3]",
        "scenes = ['rope:nodes=6']",
        "horizon = 3.0",
        "reference_window = 1.0",
        "blow_up_factor = 20.0",
        "study_base = false",
        "static_bias = false",
    ])
    (tmp_path / "grid.toml").write_text(text)
    rows = sb.sweep(**tomllib.loads(text))
    out = tmp_path / "cli"
    subprocess.run(["cargo", "run", "--release", "-q", "--", "sweep", "--file", str(tmp_path / "grid.toml"),
                    "--no-charts", "--out", str(out)], cwd=repo_root, check=True, capture_output=True)
    with open(out / "sweep.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [(r["method"], r["scene"]) for r in rows] == [(t["method"], t["scene"]) for t in table]
    assert [r["error_max_m"] for r in rows] == [float(t["error_max_m"]) for t in table]
    assert all(math.isnan(r["error_vs_study_base_max_m"]) for r in rows)


def test_preset_is_the_grid_the_arguments_apply_to():
    rows = sb.sweep(preset="damping", methods=["symplectic-euler"], time_steps=[0.01], stiffnesses=[1e3],
                    horizon=2.0, reference_window=1.0, static_bias=False, study_base=False)
    assert [r["scene"] for r in rows] == ["rope", "rope:damping_ratio=0.01", "rope:damping_ratio=0.1"]
    with pytest.raises(sb.OptionError, match="preset"):
        sb.sweep(preset="nope")


def test_default_sweep_has_the_study_grid():
    # The full study takes about a minute; its grid is checked without running it.
    rows = sb.sweep(**{**SMALL, "methods": ["pbd"], "iterations": None}, static_bias=False)
    assert [r["iterations"] for r in rows] == [1, 20, 50]
    assert {"method", "iterations", "time_step_s", "stiffness_n_per_m", "nodes", "outcome", "error_max_m",
            "static_bias_max_m", "ek_period_s", "energy_loss_per_oscillation", "wall_s"} <= set(rows[0])


TEXT_COLUMNS = {"method", "outcome", "divergence", "scene", "damping_window_mode1", "static_status"}


def test_empty_cells_are_nan_in_numeric_columns_and_none_in_text_columns():
    rows = sb.sweep(**SMALL)
    symplectic = next(r for r in rows if r["method"] == "symplectic-euler")
    # Symplectic Euler does not damp, so it never comes to rest, and it has no iterations.
    assert symplectic["outcome"] == "horizon"
    assert isinstance(symplectic["time_to_rest_s"], float) and math.isnan(symplectic["time_to_rest_s"])
    assert isinstance(symplectic["iterations"], float) and math.isnan(symplectic["iterations"])
    assert math.isnan(symplectic["diverged_at_s"]) and symplectic["divergence"] is None
    for row in rows:
        for key, value in row.items():
            if key in TEXT_COLUMNS:
                assert value is None or isinstance(value, str), (key, value)
            else:
                assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, value)
    # A present value keeps its type: iteration counts are ints.
    assert [r["iterations"] for r in rows if r["method"] == "xpbd"] == [1, 20]


def test_rows_load_into_pandas_with_numeric_dtypes():
    pd = pytest.importorskip("pandas")
    rows = sb.sweep(**SMALL)
    frame = pd.DataFrame(rows)
    assert frame.shape[0] == 5 and "error_max_m" in frame.columns
    for column in frame.columns:
        if column in TEXT_COLUMNS:
            # object or, from pandas 3, its string dtype: not numbers either way.
            assert not pd.api.types.is_numeric_dtype(frame[column]), column
        elif any(isinstance(r[column], float) for r in rows):
            assert frame[column].dtype == "float64", (column, frame[column].dtype)
        else:
            assert frame[column].dtype == "int64", (column, frame[column].dtype)
    # The empty cells the CSV has are exactly the NaNs pandas sees.
    assert frame["time_to_rest_s"].isna().tolist() == [r["outcome"] != "rest" for r in rows]
    assert frame["iterations"].dtype == "float64" and frame["iterations"].isna().sum() == 1


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(methods=["nope"]), "nope"),
        (dict(time_steps=[-0.1]), "time_step"),
        (dict(iterations={"reference": [3]}, methods=["reference"]), "iterations.reference"),
        (dict(nodes=[2]), "nodes"),
        (dict(jobs=0), "jobs"),
    ],
)
def test_bad_grids_raise_option_errors(kwargs, needle):
    with pytest.raises(sb.OptionError, match=needle):
        sb.sweep(**kwargs)


def test_stability_map_of_a_small_cloth_by_spec_or_scene():
    grid = dict(methods=["symplectic-euler", "backward-euler"], iterations=[1], time_steps=[1e-3, 1e-1],
                stiffnesses=[1e2, 1e4], horizon=2, jobs=2)
    rows = sb.stability_map(scene="cloth:nx=4,ny=4", **grid)
    # One cell per method x dt x k (backward Euler once per iteration count).
    assert len(rows) == 2 * 2 * 2
    assert {r["scene"] for r in rows} == {"cloth:nx=4,ny=4"}
    assert {r["nodes"] for r in rows} == {16}
    for r in rows:
        assert r["class"] in ("ok", "inaccurate", "no-rest", "diverged")
        assert math.isfinite(r["sag_m"]) and r["sag_m"] > 0
        if r["class"] != "diverged":
            assert math.isfinite(r["error_max_m"])
    # Symplectic Euler at dt = 0.1 and k = 1e4 is far past 2/omega_max: diverged.
    explicit = {(r["time_step_s"], r["stiffness_n_per_m"]): r["class"] for r in rows
                if r["method"] == "symplectic-euler"}
    assert explicit[(1e-1, 1e4)] == "diverged"
    assert all(r["class"] != "diverged" for r in rows if r["method"] == "backward-euler")
    # A Scene object: every spring set to each stiffness (the scene column is "custom").
    scene = sb.Scene.from_spec("cloth:nx=4,ny=4")
    given = sb.stability_map(scene=scene, **grid)
    assert len(given) == len(rows) and {r["scene"] for r in given} == {"custom"}
    assert {r["nodes"] for r in given} == {16}
    with pytest.raises(sb.OptionError, match="scene"):
        sb.stability_map(scene=3, **grid)
