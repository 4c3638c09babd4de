"""simulate against the files `conicity simulate` writes."""

from __future__ import annotations

import numpy as np
import pytest

import conicity

from conftest import DURATION_S, read_csv

TABLES = {
    "measurements": "measurements.csv",
    "truth": "truth.csv",
    "track_geometry": "track_geometry_recorded.csv",
}
FILES = [*TABLES.values(), "vehicle_truth.toml"]


def short_scenario_dict():
    """scenarios/tangent-1in40.toml, shortened, as a dict."""
    return {
        "name": "tangent-1in40",
        "description": "Tangent 3125 m, ERRI low alignment, linear contact, "
        "conicity 0.178 (S1002/60E1 1:40 at 3 mm)",
        "speed_kmh": 250.0,
        "seed": 1,
        "duration_s": DURATION_S,
        "track": {
            "segments": [{"type": "tangent", "length_m": 3125.0}],
            "irregularity": {
                "level": "low",
                "min_wavelength_m": 3.0,
                "max_wavelength_m": 150.0,
            },
        },
        "contact": {"model": "linear", "conicity": 0.178},
    }


def assert_tables_equal(got, sim_dir):
    assert list(got) == list(TABLES)
    for key, name in TABLES.items():
        expected = read_csv(sim_dir / name)
        assert list(got[key]) == list(expected), key
        for column, values in expected.items():
            assert got[key][column].dtype == np.float64
            # Bit for bit: the CSV holds shortest round-trip decimals.
            np.testing.assert_array_equal(got[key][column], values, err_msg=f"{key}.{column}")


def test_simulate_a_file_is_the_cli_run(scenario_file, sim_dir):
    got = conicity.simulate(scenario_file)
    assert len(got["measurements"]["time_s"]) == int(DURATION_S * 1000) + 1
    assert_tables_equal(got, sim_dir)


def test_simulate_a_dict_is_the_same_run(sim_dir):
    assert_tables_equal(conicity.simulate(short_scenario_dict()), sim_dir)


def test_simulate_out_writes_the_cli_files(scenario_file, sim_dir, tmp_path):
    out = tmp_path / "out"
    got = conicity.simulate(str(scenario_file), out=out)
    assert_tables_equal(got, sim_dir)
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    for name in FILES:
        assert (out / name).read_bytes() == (sim_dir / name).read_bytes(), name


def test_a_dict_with_relative_paths_reads_them_from_the_current_directory(monkeypatch, cli, tmp_path):
    # A Δr-table contact whose file name is relative to the current directory.
    (tmp_path / "tables").mkdir()
    y = np.linspace(-12.0, 12.0, 97)
    rows = "".join(f"{float(a)!r},{float(0.3 * a + 0.002 * a**3)!r}\n" for a in y)
    (tmp_path / "tables" / "worn.csv").write_text("y_mm,delta_r_mm\n" + rows)
    monkeypatch.chdir(tmp_path)
    scenario = {
        "name": "dr",
        "speed_kmh": 100.0,
        "duration_s": 0.2,
        "track": {"segments": [{"type": "tangent", "length_m": 100.0}]},
        "contact": {"model": "delta_r", "table": "tables/worn.csv"},
    }
    got = conicity.simulate(scenario)
    # The same scenario as a file elsewhere, naming the table absolutely.
    other = tmp_path / "elsewhere"
    other.mkdir()
    path = other / "dr.toml"
    path.write_text(
        'name = "dr"\nspeed_kmh = 100.0\nduration_s = 0.2\n'
        '[[track.segments]]\ntype = "tangent"\nlength_m = 100.0\n'
        f'[contact]\nmodel = "delta_r"\ntable = "{tmp_path / "tables" / "worn.csv"}"\n'
    )
    out = other / "out"
    cli.ok("simulate", path, "--out", out)
    assert_tables_equal(got, out)
    monkeypatch.chdir(other)
    with pytest.raises(conicity.InputError):
        conicity.simulate(scenario)
