"""estimate against `conicity estimate` on a simulated run: every column of
the estimates CSV and the summary JSON, to 1e-12."""

from __future__ import annotations

import json
import os
import threading
import time

import numpy as np
import pytest

import conicity

from conftest import max_abs_diff, read_csv

TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def cli_run(cli, sim_dir, tmp_path_factory):
    """The CLI's estimate with the recorded track geometry (the profile
    estimator, the default then) and its summary JSON."""
    out = tmp_path_factory.mktemp("est")
    cli.ok(
        "estimate",
        "--measurements", sim_dir / "measurements.csv",
        "--track-geometry", sim_dir / "track_geometry_recorded.csv",
        "--out", out / "estimates.csv",
        "--summary", out / "summary.json",
    )
    with open(out / "estimates.csv") as f:
        header = f.readline().strip().split(",")
    return header, read_csv(out / "estimates.csv"), json.loads((out / "summary.json").read_text())


def report(name, diffs):
    worst = max(diffs, key=diffs.get)
    print(f"{name}: {len(diffs)} columns, max |Python − CLI| = {diffs[worst]:.3e} ({worst})")


def assert_estimates_equal(got, header, expected, name):
    assert isinstance(got, conicity.Estimates)
    assert list(got.keys()) == header
    diffs = {}
    for column in header:
        assert got[column].dtype == np.float64
        diffs[column] = max_abs_diff(got[column], expected[column])
    report(name, diffs)
    bad = {c: d for c, d in diffs.items() if not d <= TOLERANCE}
    assert not bad, f"columns differing by more than {TOLERANCE}: {bad}"


def assert_json_close(got, expected, where="summary_json"):
    """The summary dict equals the CLI's JSON to 1e-12 (lists of points are
    dicts of columns)."""
    if isinstance(expected, dict):
        assert list(got) == list(expected), where
        for k in expected:
            assert_json_close(got[k], expected[k], f"{where}.{k}")
    elif isinstance(expected, list) and expected and isinstance(expected[0], dict):
        if isinstance(got, dict):
            assert list(got) == list(expected[0]), where
            for k, values in got.items():
                column = np.array([np.nan if r[k] is None else r[k] for r in expected], dtype=float)
                assert max_abs_diff(values, column) <= TOLERANCE, f"{where}.{k}"
        else:
            assert len(got) == len(expected), where
            for i, (g, e) in enumerate(zip(got, expected)):
                assert_json_close(g, e, f"{where}[{i}]")
    elif isinstance(expected, list):
        assert max_abs_diff(np.asarray(got, dtype=float),
                            np.array([np.nan if v is None else v for v in expected], dtype=float)) <= TOLERANCE, where
    elif isinstance(expected, float):
        assert abs(got - expected) <= TOLERANCE, (where, got, expected)
    else:
        assert got == expected, (where, got, expected)


def test_estimate_of_files_is_the_cli_estimate(cli_run, sim_dir):
    header, expected, summary_json = cli_run
    got = conicity.estimate(
        sim_dir / "measurements.csv", track_geometry=str(sim_dir / "track_geometry_recorded.csv")
    )
    assert_estimates_equal(got, header, expected, "files")
    assert got.summary["rows"] == len(expected["time_s"])
    assert got.summary["contact"] == "profile"
    np.testing.assert_allclose(
        got.summary["conicity"],
        [expected["conicity_1"][-1], expected["conicity_2"][-1]],
        rtol=0, atol=TOLERANCE,
    )
    assert_json_close(got.summary_json, summary_json)


def test_estimate_of_arrays_is_the_cli_estimate(cli_run, sim_dir):
    header, expected, _ = cli_run
    measurements = read_csv(sim_dir / "measurements.csv")
    track = read_csv(sim_dir / "track_geometry_recorded.csv")
    got = conicity.estimate(measurements, track_geometry=track)
    assert_estimates_equal(got, header, expected, "arrays")


def test_estimate_of_a_simulation_in_memory_is_the_cli_estimate(cli_run, scenario_file):
    header, expected, _ = cli_run
    run = conicity.simulate(scenario_file)
    got = conicity.estimate(run["measurements"], track_geometry=run["track_geometry"])
    assert_estimates_equal(got, header, expected, "simulate → estimate")


def test_a_config_dict_is_the_config_file(cli, sim_dir, tmp_path):
    text = (
        "speed_kmh = 250.0\n"
        "[estimator]\n"
        'contact = "linear"\n'
        'track_geometry = "unknown"\n'
    )
    path = tmp_path / "c.toml"
    path.write_text(text)
    out = tmp_path / "e.csv"
    cli.ok("estimate", "--measurements", sim_dir / "measurements.csv", "--config", path, "--out", out)
    with open(out) as f:
        header = f.readline().strip().split(",")
    expected = read_csv(out)
    config = {"speed_kmh": 250.0, "estimator": {"contact": "linear", "track_geometry": "unknown"}}
    for c in (path, str(path), config):
        got = conicity.estimate(str(sim_dir / "measurements.csv"), config=c)
        assert got.summary["contact"] == "linear"
        assert_estimates_equal(got, header, expected, f"config {type(c).__name__}")


def test_a_missing_sample_is_nan(cli, sim_dir, tmp_path):
    # An empty field in the CSV and NaN in an array are the same input.
    measurements = read_csv(sim_dir / "measurements.csv")
    measurements["gyro_bogie_radps"][100:110] = np.nan
    path = tmp_path / "m.csv"
    with open(sim_dir / "measurements.csv") as f:
        lines = f.read().splitlines()
    header = lines[0].split(",")
    k = header.index("gyro_bogie_radps")
    for i in range(100, 110):
        fields = lines[i + 1].split(",")
        fields[k] = ""
        lines[i + 1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "e.csv"
    cli.ok("estimate", "--measurements", path, "--out", out)
    expected = read_csv(out)
    got = conicity.estimate(measurements)
    assert_estimates_equal(got, list(expected), expected, "missing samples")
    full = conicity.estimate(read_csv(sim_dir / "measurements.csv"))
    assert not np.array_equal(full["dyw1_mps"], got["dyw1_mps"])


def test_to_arrow(cli_run, sim_dir):
    header, expected, _ = cli_run
    if os.environ.get("CONICITY_REQUIRE_PYARROW") == "1":
        import pyarrow  # noqa: F401  (must be installed: tests/python.rs does)
    else:
        pytest.importorskip("pyarrow")
    got = conicity.estimate(sim_dir / "measurements.csv", sim_dir / "track_geometry_recorded.csv")
    table = got.to_arrow()
    assert table.column_names == header
    assert table.num_rows == len(expected["time_s"])
    for column in header:
        np.testing.assert_array_equal(table.column(column).to_numpy(), got[column])


def test_the_result_is_read_only(sim_dir):
    got = conicity.estimate(sim_dir / "measurements.csv")
    with pytest.raises(ValueError):
        got["time_s"][0] = 1.0
    with pytest.raises(TypeError):
        got["time_s"] = np.zeros(3)  # type: ignore[index]


def test_the_gil_is_released_while_estimating(sim_dir):
    # The estimate runs in a thread while this one loops, noting the longest
    # pause between two of its iterations. Were the GIL held during the
    # filter run, this thread would stand still for all of it.
    measurements = read_csv(sim_dir / "measurements.csv")
    track = read_csv(sim_dir / "track_geometry_recorded.csv")
    result = {}
    t = threading.Thread(target=lambda: result.setdefault("e", conicity.estimate(measurements, track)))
    t0 = time.perf_counter()
    t.start()
    last, longest = t0, 0.0
    while t.is_alive():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    elapsed = time.perf_counter() - t0
    t.join()
    assert isinstance(result.get("e"), conicity.Estimates)
    print(f"estimate took {elapsed:.3f} s; this thread's longest pause {longest * 1e3:.1f} ms")
    assert elapsed > 0.1, "the estimate was too short to tell"
    assert longest < elapsed / 4
