"""The virtual environment of the FilterPy comparison scripts.

`benches/filterpy_compare.py`, `filterpy_radar_compare.py` and
`filterpy_ukf_compare.py` run against FilterPy 1.4.5 and numpy from PyPI in
`benches/.venv-filterpy`, which the first of them to run creates; each then
re-executes itself inside it, so a fresh clone needs only Python 3 with
`venv`, and cargo.
"""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, "benches", ".venv-filterpy")
PACKAGES = ["filterpy==1.4.5", "numpy"]


def in_venv():
    """Whether this interpreter is the environment's."""
    return os.path.realpath(sys.prefix) == os.path.realpath(VENV)


def ensure_venv(script):
    """Creates the environment (once) and re-executes `script` inside it
    with the same arguments."""
    python = os.path.join(VENV, "bin", "python")
    if not os.path.exists(python):
        print(f"creating {VENV} with {', '.join(PACKAGES)}", flush=True)
        subprocess.run([sys.executable, "-m", "venv", VENV], check=True)
        subprocess.run([python, "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
        subprocess.run([python, "-m", "pip", "install", "--quiet", *PACKAGES], check=True)
    os.execv(python, [python, os.path.abspath(script), *sys.argv[1:]])
