"""The linear-algebra library a run's numbers came from, recorded beside them.

Every draw of a run comes from its seed, and the same seed gives byte-identical trial files
on one machine whatever the number of workers. Across machines one thing can still move
the numbers: the BLAS kernel. OpenBLAS (the one numpy's and scipy's wheels ship) picks a
kernel for the CPU it finds at import; kernels sum in different orders, the classifier's
fit (scikit-learn's L-BFGS) moves in its last bits, and a trial whose Pr(peel) sits at a
threshold can flip. Measured on the 2-core AMD EPYC VM at 2026-12-24 (docs/simulator.md,
"Reproducing a number on another machine"): ``edgecut reproduce`` on ``configs/paper.toml``
gives the paper's controller 23 / 50 with the kernel OpenBLAS picks there (Haswell) and
25 / 50 with ``OPENBLAS_CORETYPE=SkylakeX``; the simulator's own trials (the nominal DMP,
the open loop) did not move there, and moved on one segment of 6800 across the K = 4
table's 17 worlds between two machines.

:func:`blas_info` reads the kernel through ``threadpoolctl`` (a dependency of
scikit-learn's and edgecut's); ``results.json``, ``ablation.json`` and ``edgecut info``
carry it, so two runs that differ can be told apart by it. ``OPENBLAS_CORETYPE``, set
before Python starts, chooses the kernel.
"""

from __future__ import annotations

from typing import Any

__all__ = ["blas_info"]


def blas_info() -> list[dict[str, Any]]:
    """The BLAS libraries loaded in this process, one entry each (JSON-safe).

    Returns:
        A list of ``{"library", "version", "kernel", "threads"}``, sorted (the order the
        libraries loaded in varies from process to process): the implementation
        (``"openblas"``, ``"mkl"``, ...), its version, the kernel it chose for this CPU
        (OpenBLAS's ``architecture``; ``None`` where the library does not say) and its
        thread count. Empty if no BLAS is loaded.

    Example:
        >>> info = blas_info()
        >>> all(set(entry) == {"library", "version", "kernel", "threads"} for entry in info)
        True
    """
    import numpy  # noqa: F401  (loads numpy's BLAS, so threadpoolctl can see it)
    from threadpoolctl import threadpool_info

    entries = []
    for pool in threadpool_info():
        if pool.get("user_api") != "blas":
            continue
        kernel = pool.get("architecture")
        entries.append(
            {
                "library": str(pool.get("internal_api")),
                "version": None if pool.get("version") is None else str(pool["version"]),
                "kernel": None if kernel is None else str(kernel),
                "threads": int(pool.get("num_threads", 0)),
            }
        )
    return sorted(entries, key=lambda e: (e["library"], e["version"] or "", e["kernel"] or ""))
