"""A non-editable install finds its configs and pre-trained checkpoint (package data)."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_install_finds_configs_from_another_folder(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(ROOT)], check=True,
                   cwd=tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = subprocess.run([str(venv / "bin" / "sgunet"), "info", "sgunet_abcd"], capture_output=True, text=True,
                       cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    assert "717702" in r.stdout
    located = subprocess.run([str(py), "-c", "import sgunet.config as c; print(c.CONFIG_DIR)"], capture_output=True,
                             text=True, cwd=elsewhere).stdout
    assert str(venv) in located  # the installed copy, not this checkout
