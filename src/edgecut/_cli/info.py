"""``edgecut info``: the installed versions (its body, out of ``cli`` to keep that short)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import typer

from edgecut._numerics import blas_info
from edgecut._version import __version__

__all__ = ["info_command"]


def info_command() -> None:
    """Print the installed versions of edgecut and its physics and learning dependencies.

    Example:
        edgecut info
    """
    import mujoco
    import numpy
    import sklearn

    typer.echo(f"edgecut {__version__}")
    typer.echo(f"mujoco {mujoco.__version__}")
    typer.echo(f"numpy {numpy.__version__}")
    typer.echo(f"scikit-learn {sklearn.__version__}")
    for blas in blas_info():
        kernel = blas["kernel"] or "not reported"
        typer.echo(
            f"BLAS {blas['library']} {blas['version']}, kernel {kernel}, {blas['threads']} "
            "threads (OPENBLAS_CORETYPE chooses the kernel: docs/simulator.md)"
        )
    try:
        typer.echo(f"rerun-sdk {version('rerun-sdk')} (the live view, --view)")
    except PackageNotFoundError:
        typer.echo("rerun-sdk not installed (the live view: pip install 'edgecut[view]')")
