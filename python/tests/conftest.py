"""Fixtures of the Python package's tests: the `conicity` command line (the
independent truth the bindings are compared with) and a short simulated run
written by it.

tests/python.rs at the repository root runs these tests under `cargo test`
and passes the command's path in CARGO_BIN_EXE_conicity.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "tangent-1in40.toml"
# Shortened from the file's 45 s so that the whole suite stays short.
DURATION_S = 4.0


class Cli:
    """Runs the `conicity` command."""

    def __init__(self, exe: Path) -> None:
        self.exe = exe

    def run(self, *args: object, cwd: object = None) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(self.exe), *map(str, args)],
            cwd=cwd,
            capture_output=True,
            text=True,
        )

    def ok(self, *args: object, cwd: object = None) -> str:
        r = self.run(*args, cwd=cwd)
        assert r.returncode == 0, f"conicity {args} failed ({r.returncode}): {r.stderr}"
        return r.stdout

    def error(self, *args: object, cwd: object = None) -> tuple:
        """The command's exit status and the message after `conicity: error: `."""
        r = self.run(*args, cwd=cwd)
        assert r.returncode != 0, f"conicity {args} succeeded; expected an error"
        lines = [l for l in r.stderr.splitlines() if l.startswith("conicity: error: ")]
        assert len(lines) == 1, f"expected one error line, got: {r.stderr!r}"
        return r.returncode, lines[0][len("conicity: error: ") :]


@pytest.fixture(scope="session")
def cli() -> Cli:
    exe = os.environ.get("CARGO_BIN_EXE_conicity")
    if not exe:
        built = REPO / "target" / "release" / "conicity"
        if not built.exists():
            pytest.fail(
                "set CARGO_BIN_EXE_conicity to the `conicity` binary "
                "(tests/python.rs does; or `cargo build --release` first)"
            )
        exe = str(built)
    return Cli(Path(exe))


def short_scenario_text() -> str:
    text = SCENARIO.read_text()
    assert "duration_s" not in text
    # Top-level keys must come before the first table.
    return text.replace("seed = 1\n", f"seed = 1\nduration_s = {DURATION_S}\n", 1)


@pytest.fixture(scope="session")
def scenario_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "tangent-short.toml"
    path.write_text(short_scenario_text())
    return path


@pytest.fixture(scope="session")
def sim_dir(cli: Cli, scenario_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`conicity simulate` of the shortened scenario."""
    out = tmp_path_factory.mktemp("sim")
    cli.ok("simulate", scenario_file, "--out", out)
    return out


def read_csv(path: Path) -> Dict[str, np.ndarray]:
    """A CSV of numbers as columns (an empty field is NaN), in the header's
    order; Python's float() parses Rust's shortest round-trip output to the
    same double."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {
        name: np.array([float(r[i]) if r[i] != "" else math.nan for r in body])
        for i, name in enumerate(header)
    }


def write_csv(path: Path, header: Sequence[str], rows: List[List[str]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def csv_rows(path: Path) -> tuple:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a − b| over the entries; NaN must be in the same places."""
    assert a.shape == b.shape, (a.shape, b.shape)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    assert np.array_equal(nan_a, nan_b), "NaN in different places"
    if np.all(nan_a):
        return 0.0
    return float(np.max(np.abs(a[~nan_a] - b[~nan_b])))


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst
