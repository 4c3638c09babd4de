"""geometry, conicity_function and stability against the command line's
--json output (the same computation reached through the CLI)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import conicity

from conftest import write_csv


def assert_same_document(py: dict, cli: dict, path: str = "") -> None:
    """A dict of the bindings equals the CLI's JSON: same keys in the same
    order, equal scalars, lists equal to the arrays (a list of points equal
    to a dict of columns)."""
    assert list(py) == list(cli), path
    for key, c in cli.items():
        p, where = py[key], f"{path}.{key}"
        if isinstance(c, dict):
            assert isinstance(p, dict), where
            assert_same_document(p, c, where)
        elif isinstance(c, list) and c and isinstance(c[0], dict):
            assert list(p) == list(c[0]), where
            for column, values in p.items():
                expected = [np.nan if r[column] is None else r[column] for r in c]
                assert isinstance(values, np.ndarray), where
                np.testing.assert_array_equal(values, np.array(expected), err_msg=where)
        elif isinstance(c, list):
            assert isinstance(p, np.ndarray), where
            np.testing.assert_array_equal(p, np.array(c, dtype=float), err_msg=where)
        else:
            assert p == c and type(p) is type(c), (where, p, c)


def test_geometry_is_the_cli_json(cli):
    expected = json.loads(cli.ok("geometry", "--wheel", "s1002", "--rail", "60e1",
                                 "--inclination", "20", "--gauge", "1437", "--json"))
    got = conicity.geometry(wheel="s1002", rail="60e1", inclination=20, gauge=1437.0)
    assert_same_document(got, expected)
    assert got["curve"]["amplitude_mm"][0] == 0.5
    assert got["curve"]["kinematic"].dtype == np.float64


def test_geometry_defaults_are_the_cli_defaults(cli):
    assert_same_document(conicity.geometry(), json.loads(cli.ok("geometry", "--json")))


def test_vertical_rails(cli):
    expected = json.loads(cli.ok("geometry", "--inclination", "inf", "--json"))
    got = conicity.geometry(inclination=float("inf"))
    assert "inclination_n" not in got
    assert_same_document(got, expected)


def cone_table(tmp_path, half_conicity=0.15):
    y = np.linspace(-12.0, 12.0, 241)
    dr = 2 * half_conicity * y + 0.004 * y**3
    path = tmp_path / "worn.csv"
    write_csv(path, ["y_mm", "delta_r_mm"], [[repr(float(a)), repr(float(b))] for a, b in zip(y, dr)])
    return path, y, dr


def test_conicity_function_of_a_file_is_the_cli_json(cli, tmp_path):
    path, _, _ = cone_table(tmp_path)
    expected = json.loads(cli.ok("geometry", "--delta-r", path, "--json"))
    got = conicity.conicity_function(path)
    assert_same_document(got, expected)
    assert_same_document(conicity.geometry(delta_r=str(path)), expected)


def test_conicity_function_of_arrays_equals_the_file(cli, tmp_path):
    path, y, dr = cone_table(tmp_path)
    expected = json.loads(cli.ok("geometry", "--delta-r", path, "--json"))
    got = conicity.conicity_function({"y_mm": y, "delta_r_mm": dr})
    assert "delta_r_file" not in got
    del expected["delta_r_file"]
    assert got["label"] == "Δr table"
    expected["label"] = "Δr table"
    assert_same_document(got, expected)


def test_conicity_of_a_cone_is_its_half_slope():
    # Δr = 2λy: every EN 15302 method gives λ at every amplitude.
    y = np.linspace(-10.0, 10.0, 201)
    f = conicity.conicity_function({"y_mm": y, "delta_r_mm": 0.4 * y})
    for method in ("harmonic", "kinematic", "regression"):
        assert f["tan_gamma_e_3mm"][method] == pytest.approx(0.2, abs=1e-9)
        np.testing.assert_allclose(f["curve"][method], 0.2, atol=1e-9)
    assert f["np_per_mm"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("speed", [250.0, 120.0])
def test_stability_is_the_cli_json(cli, speed):
    expected = json.loads(cli.ok("stability", "--speed", speed, "--json"))
    got = conicity.stability(speed)
    assert_same_document(got, expected)
    curve = got["critical_speed_kmh"]
    assert curve["stable_at_speed"].dtype == bool
    # null critical speed (stable up to the search limit) is NaN.
    assert np.array_equal(
        np.isnan(curve["critical_speed_kmh"]),
        [p["critical_speed_kmh"] is None for p in expected["critical_speed_kmh"]],
    )


def test_stability_with_a_vehicle_file(cli, tmp_path):
    # The truth vehicle `conicity simulate` writes is a vehicle file.
    sim = tmp_path / "sim"
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'name = "v"\nspeed_kmh = 100.0\nduration_s = 0.01\n'
        '[[track.segments]]\ntype = "tangent"\nlength_m = 100.0\n'
        '[contact]\nmodel = "linear"\nconicity = 0.2\n'
        "[vehicle.uncertainty]\ncreep = 0.2\nsuspension = 0.1\n"
    )
    cli.ok("simulate", scenario, "--out", sim)
    path = sim / "vehicle_truth.toml"
    expected = json.loads(cli.ok("stability", "--vehicle", path, "--json"))
    assert expected["vehicle"] == str(path)
    assert_same_document(conicity.stability(250.0, vehicle=path), expected)
