"""CasADi functions compiled to C once and cached on disk.

The row functions of the identification and the kinematic functions of the
inverse kinematics depend only on the model, so they are generated as C,
compiled with the system C compiler and cached (``$SYMCAL_CACHE`` or
``~/.cache/symcal``), keyed by a hash of the source. A missing or failing
compiler falls back to CasADi's SX virtual machine with a warning.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["cache_dir", "compiled_functions", "padded_map", "mapped_pose_residuals"]

_CFLAGS = ["-O2", "-shared", "-fPIC"]


def cache_dir() -> Path:
    """Where compiled row functions are kept."""
    root = os.environ.get("SYMCAL_CACHE")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "symcal"


def _compile(functions: list, tag: str) -> Path:
    cg = ca.CodeGenerator(f"symcal_{tag}.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    src = cg.dump()
    key = hashlib.sha256((src + " ".join(_CFLAGS) + ca.__version__).encode()).hexdigest()[:20]
    out_dir = cache_dir()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".write-test"
        probe.touch()
        probe.unlink()
    except OSError:
        out_dir = Path(tempfile.gettempdir()) / "symcal-cache"
        out_dir.mkdir(parents=True, exist_ok=True)
    so = out_dir / f"{tag}_{key}.so"
    if so.exists():
        return so
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise OSError(f"no C compiler ({cc}) on PATH")
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        c_file = Path(tmp) / f"{tag}.c"
        c_file.write_text(src)
        tmp_so = Path(tmp) / so.name
        subprocess.run([cc, *_CFLAGS, str(c_file), "-o", str(tmp_so)], check=True,
                       capture_output=True, timeout=600)
        os.replace(tmp_so, so)  # atomic: concurrent builds agree
    return so


def padded_map(fun: ca.Function, cache: dict, m: int):
    """``fun`` mapped over the next power of two >= m, built once per size into `cache`.

    Iterative solvers call a batch whose size shrinks as rows converge; padding
    to a few sizes avoids a new ``Function.map`` at every iteration.

    Returns
    -------
    mapped : casadi.Function
    size : int
    """
    size = 1 << max(0, int(np.ceil(np.log2(max(m, 1)))))
    if size not in cache:
        cache[size] = fun.map(size)
    return cache[size], size


def compiled_functions(functions: list, tag: str) -> list:
    """`functions` as compiled C (cached like the row functions), or unchanged without a compiler.

    A failure to compile warns once and returns the SX functions: the same
    numbers, slower.
    """
    try:
        so = _compile(functions, tag)
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        warnings.warn(f"symcal: compiling {tag} failed ({exc}); using CasADi's SX virtual "
                      "machine (same results, slower)", RuntimeWarning, stacklevel=2)
        return list(functions)
    return [ca.external(f.name(), str(so)) for f in functions]


def mapped_pose_residuals(fun: ca.Function, cache: dict, q, p, T, k: int):
    """A pose residual ``fun(q, p, T) -> (e, de/dq)`` mapped over the rows of `q` and `T`.

    The batch is padded to the next power of two (:func:`padded_map`) with
    zero joints and identity targets.

    Returns
    -------
    e : ndarray, shape (m, k)
    J : ndarray, shape (m, k, n)
    """
    m, n = q.shape
    mapped, size = padded_map(fun, cache, m)
    pad = size - m
    if pad:
        q = np.vstack([q, np.zeros((pad, n))])
        T = np.concatenate([T, np.repeat(np.eye(4)[None], pad, 0)])
    e, J = mapped(q.T, p, T.transpose(1, 0, 2).reshape(4, -1))
    return np.asarray(e).T[:m], np.asarray(J).reshape(k, size, n).transpose(1, 0, 2)[:m]
