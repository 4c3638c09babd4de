"""Errors: the exceptions carry exactly the message the command line prints
after `conicity: error: `, and the class says what the exit status says."""

from __future__ import annotations

import numpy as np
import pytest

import conicity

from conftest import csv_rows, read_csv, write_csv


def check_same_error(cli_result, call, cls):
    """`call()` raises `cls` with the CLI's message and exit status."""
    code, message = cli_result
    with pytest.raises(conicity.ConicityError) as info:
        call()
    e = info.value
    assert type(e) is cls, (type(e), str(e))
    assert str(e) == message
    assert e.exit_code == code
    return e


def bad_measurements(sim_dir, tmp_path, edit):
    header, rows = csv_rows(sim_dir / "measurements.csv")
    header, rows = edit(list(header), [list(r) for r in rows[:200]])
    path = tmp_path / "bad.csv"
    write_csv(path, header, rows)
    return path


def estimate_both(cli, tmp_path, measurements, config=None):
    args = ["estimate", "--measurements", measurements, "--out", tmp_path / "e.csv"]
    if config is not None:
        args += ["--config", config]
    return cli.error(*args)


def test_bad_number_in_a_field(cli, sim_dir, tmp_path):
    def edit(header, rows):
        rows[5][header.index("accel_bogie_mps2")] = "0.1x"
        return header, rows

    path = bad_measurements(sim_dir, tmp_path, edit)
    result = estimate_both(cli, tmp_path, path)
    assert result[1].startswith(f"{path}:7: field `accel_bogie_mps2`: ")
    check_same_error(result, lambda: conicity.estimate(path), conicity.InputError)


def without_gyro(header, rows):
    k = header.index("gyro_bogie_radps")
    return header[:k] + header[k + 1 :], [r[:k] + r[k + 1 :] for r in rows]


def test_missing_column(cli, sim_dir, tmp_path):
    path = bad_measurements(sim_dir, tmp_path, without_gyro)
    result = estimate_both(cli, tmp_path, path)
    assert "gyro_bogie_radps" in result[1]
    check_same_error(result, lambda: conicity.estimate(str(path)), conicity.InputError)


def repeated_time(header, rows):
    rows[10][0] = rows[9][0]
    return header, rows


def test_non_increasing_time(cli, sim_dir, tmp_path):
    path = bad_measurements(sim_dir, tmp_path, repeated_time)
    result = estimate_both(cli, tmp_path, path)
    assert result[1].startswith(f"{path}:12:")
    check_same_error(result, lambda: conicity.estimate(path), conicity.InputError)


@pytest.mark.parametrize(
    "text",
    [
        "speed_kmh = -5\n",
        "speedkmh = 250\n",
        '[estimator]\nfilter = "kalman"\n',
    ],
)
def test_bad_config_key_or_value(cli, sim_dir, tmp_path, text):
    config = tmp_path / "c.toml"
    config.write_text(text)
    m = sim_dir / "measurements.csv"
    result = estimate_both(cli, tmp_path, m, config)
    assert result[1].startswith(f"{config}:")
    check_same_error(result, lambda: conicity.estimate(m, config=config), conicity.InputError)


def test_missing_file(cli, sim_dir, tmp_path):
    missing = tmp_path / "nowhere" / "measurements.csv"
    result = estimate_both(cli, tmp_path, missing)
    e = check_same_error(result, lambda: conicity.estimate(missing), conicity.FileError)
    assert isinstance(e, OSError)
    # A missing track geometry and a missing config file alike.
    m = sim_dir / "measurements.csv"
    result = cli.error("estimate", "--measurements", m, "--track-geometry", missing,
                       "--out", tmp_path / "e.csv")
    check_same_error(result, lambda: conicity.estimate(m, track_geometry=missing), conicity.FileError)
    result = estimate_both(cli, tmp_path, m, missing)
    check_same_error(result, lambda: conicity.estimate(m, config=missing), conicity.FileError)


def test_errors_in_arrays_name_the_argument_and_the_csv_line(cli, sim_dir, tmp_path):
    # The message of the same input as a file, with `<measurements>` for the
    # file name; line = row index + 2, as in the CSV.
    for edit in (repeated_time, without_gyro):
        path = bad_measurements(sim_dir, tmp_path, edit)
        code, message = estimate_both(cli, tmp_path, path)
        expected = (code, message.replace(str(path), "<measurements>"))
        columns = read_csv(path)
        check_same_error(expected, lambda: conicity.estimate(columns), conicity.InputError)


def test_errors_in_a_config_dict(cli, sim_dir, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("speed_kmh = -5\n")
    m = sim_dir / "measurements.csv"
    code, message = estimate_both(cli, tmp_path, m, config)
    expected = (code, message.replace(str(config), "<config dict>"))
    check_same_error(expected, lambda: conicity.estimate(m, config={"speed_kmh": -5}),
                     conicity.InputError)
    with pytest.raises(conicity.InputError, match=r"config: key `estimator.x`: a NoneType cannot"):
        conicity.estimate(m, config={"estimator": {"x": None}})


def test_bad_arrays(sim_dir):
    columns = read_csv(sim_dir / "measurements.csv")
    columns["time_s"] = np.stack([columns["time_s"], columns["time_s"]])
    with pytest.raises(conicity.InputError, match=r"^measurements: field `time_s`: expected a 1-D array"):
        conicity.estimate(columns)
    with pytest.raises(conicity.InputError, match=r"^measurements: expected a file path or a mapping"):
        conicity.estimate(42)


def test_geometry_and_stability_arguments(cli):
    check_same_error(cli.error("geometry", "--gauge", "10"),
                     lambda: conicity.geometry(gauge=10), conicity.InputError)
    check_same_error(cli.error("stability", "--speed", "-1"),
                     lambda: conicity.stability(-1), conicity.InputError)
    check_same_error(cli.error("geometry", "--wheel", "/nonexistent/wheel.txt"),
                     lambda: conicity.geometry(wheel="/nonexistent/wheel.txt"), conicity.FileError)


def test_bad_delta_r_table(cli, tmp_path):
    path = tmp_path / "dr.csv"
    path.write_text("y_mm,delta_r_mm\n-5,-1\n0,0\n0,0.1\n5,1\n")
    check_same_error(cli.error("geometry", "--delta-r", path),
                     lambda: conicity.conicity_function(path), conicity.InputError)
    with pytest.raises(conicity.InputError, match="missing key `delta_r_mm`"):
        conicity.conicity_function({"y_mm": [1.0, 2.0, 3.0]})
    with pytest.raises(conicity.InputError):
        conicity.conicity_function({"y_mm": [0.0, 0.0, 1.0], "delta_r_mm": [0.0, 0.1, 0.2]})


def test_bad_scenario(cli, scenario_file, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_file.read_text().replace("speed_kmh = 250.0", "speed_kmh = -250.0"))
    result = cli.error("simulate", path, "--out", tmp_path / "out")
    assert result[1].startswith(f"{path}:")
    check_same_error(result, lambda: conicity.simulate(path), conicity.InputError)
    with pytest.raises(conicity.InputError, match=r"^<scenario dict>:\d+: field `speed_kmh`"):
        conicity.simulate({"name": "x", "speed_kmh": -250.0,
                           "track": {"segments": [{"type": "tangent", "length_m": 100.0}]},
                           "contact": {"model": "linear", "conicity": 0.2}})
