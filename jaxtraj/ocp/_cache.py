"""Opt-in persistent cache of compiled XLA kernels, shared across processes.

JAX's persistent cache skips kernels that compile in under a second by default; ours
compile in 0.3–3 s each, so the threshold is lowered to cache all of them. A second run
of the same problem shapes then loads its kernels instead of compiling them.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

__all__ = ["enable_compilation_cache", "default_cache_dir"]


def default_cache_dir() -> Path:
    """``$JAXTRAJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/jaxtraj/xla``, else ``~/.cache/jaxtraj/xla``."""
    if os.environ.get("JAXTRAJ_CACHE_DIR"):
        return Path(os.environ["JAXTRAJ_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "jaxtraj" / "xla"


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path:
    """Store compiled kernels under ``path`` (default :func:`default_cache_dir`) and reuse them."""
    directory = Path(path) if path is not None else default_cache_dir()
    directory.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return directory
