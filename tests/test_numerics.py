"""edgecut._numerics: the BLAS kernel a run's numbers came from."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

from edgecut._numerics import blas_info


def test_blas_info_lists_the_loaded_blas_with_its_kernel() -> None:
    info = blas_info()
    assert info, "numpy's BLAS is loaded once edgecut._numerics has run"
    for entry in info:
        assert set(entry) == {"library", "version", "kernel", "threads"}
        assert isinstance(entry["library"], str) and entry["library"]
        assert isinstance(entry["threads"], int) and entry["threads"] >= 1
    json.dumps(info)  # results.json and ablation.json carry it


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="an x86 kernel")
def test_the_kernel_reported_is_the_one_openblas_coretype_chose() -> None:
    if not any(e["library"] == "openblas" for e in blas_info()):
        pytest.skip("numpy's BLAS here is not OpenBLAS")
    code = "import json; from edgecut._numerics import blas_info; print(json.dumps(blas_info()))"
    env = {**os.environ, "OPENBLAS_CORETYPE": "Sandybridge"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True
    ).stdout
    kernels = {e["kernel"] for e in json.loads(out) if e["library"] == "openblas"}
    assert kernels == {"Sandybridge"}


def test_info_prints_the_blas_kernel() -> None:
    from typer.testing import CliRunner

    from edgecut.cli import app

    result = CliRunner().invoke(app, ["info"])
    assert result.exit_code == 0, result.output
    for entry in blas_info():
        assert f"BLAS {entry['library']} {entry['version']}" in result.output
