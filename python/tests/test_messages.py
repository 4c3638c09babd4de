"""estimate's notes and warnings (TableEstimate.messages) against what
`conicity estimate` prints on stderr for the same recording: each issued as
a conicity.ConicityWarning and kept in Estimates.messages, in order."""

from __future__ import annotations

import csv
import warnings

import pytest

import conicity


def cli_messages(cli, *args) -> list:
    """The lines `conicity estimate` prints on stderr before its summary
    (`estimate: N rows, …`)."""
    r = cli.run("estimate", *args)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    end = next(i for i, l in enumerate(lines) if l.startswith("estimate: ") and " rows, " in l)
    return lines[:end]


def estimate_with_warnings(*args) -> tuple:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        e = conicity.estimate(*args)
    ours = [w for w in caught if issubclass(w.category, conicity.ConicityWarning)]
    # Issued where estimate was called, not inside the package.
    assert all(w.filename == __file__ for w in ours), [w.filename for w in ours]
    return e, [str(w.message) for w in ours]


@pytest.fixture(scope="module")
def varying_speed(sim_dir, tmp_path_factory):
    """The run's measurements with `speed_mps` ramped from 0.85 to 1.15
    times the configured 250 km/h: outside the ±5 % the linear-contact
    filters tolerate."""
    with open(sim_dir / "measurements.csv", newline="") as f:
        rows = list(csv.reader(f))
    i = rows[0].index("speed_mps")
    n = len(rows) - 1
    for k, r in enumerate(rows[1:]):
        r[i] = repr(float(r[i]) * (0.85 + 0.3 * k / (n - 1)))
    path = tmp_path_factory.mktemp("speed") / "measurements.csv"
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)
    return path


def test_the_warning_class():
    assert issubclass(conicity.ConicityWarning, UserWarning)
    assert not issubclass(conicity.ConicityWarning, conicity.ConicityError)
    assert conicity.ConicityWarning.__module__ == "conicity"


def test_a_speed_warning_is_the_clis(cli, varying_speed, tmp_path):
    expected = cli_messages(cli, "--measurements", varying_speed, "--out", tmp_path / "e.csv")
    assert len(expected) == 1 and "the recording's speed ranges over 212.5 … 287.5 km/h" in expected[0]
    e, issued = estimate_with_warnings(varying_speed)
    assert e.summary["contact"] == "linear"
    assert e.messages == expected
    assert issued == expected


def test_the_track_record_note_is_the_clis(cli, sim_dir, tmp_path):
    m, t = sim_dir / "measurements.csv", sim_dir / "track_geometry_recorded.csv"
    expected = cli_messages(
        cli, "--measurements", m, "--track-geometry", t, "--out", tmp_path / "e.csv"
    )
    assert len(expected) == 1 and "track record" in expected[0]
    e, issued = estimate_with_warnings(m, t)
    assert e.summary["contact"] == "profile"
    assert e.messages == expected
    assert issued == expected


def test_no_message_no_warning(cli, sim_dir, tmp_path):
    m = sim_dir / "measurements.csv"
    assert cli_messages(cli, "--measurements", m, "--out", tmp_path / "e.csv") == []
    e, issued = estimate_with_warnings(m)
    assert e.messages == [] and issued == []


def test_warnings_can_be_errors(varying_speed):
    with warnings.catch_warnings():
        warnings.simplefilter("error", conicity.ConicityWarning)
        with pytest.raises(conicity.ConicityWarning, match="speed ranges over"):
            conicity.estimate(varying_speed)
