"""Output files: checked before a run, written whole or not at all, strict JSON.

* :func:`check_writable` finds an output that cannot be written before any work starts (a
  missing permission, a directory in the way, a figure format matplotlib cannot write), so a
  long run is never lost at its end.
* :func:`write_text` and :func:`save_figure` write to a temporary file beside the target and
  rename it into place (atomic on POSIX), holding off a forced exit on Ctrl-C meanwhile
  (:func:`jaxtraj._interrupt.writing`): a file is either the complete new one or absent.
* :func:`to_json` writes standard JSON (RFC 8259): non-finite numbers (an obstacle-free
  world's infinite clearance, a measure that does not exist) become ``null``, which every
  strict parser (JavaScript's ``JSON.parse``) reads; Python's default would write ``Infinity``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from . import _interrupt

__all__ = ["check_writable", "figure_formats", "save_figure", "strict", "to_json", "write_text"]


def figure_formats() -> tuple[str, ...]:
    """File suffixes (without the dot) that matplotlib can write, e.g. ``png``, ``pdf``, ``svg``."""
    from matplotlib.figure import Figure

    return tuple(sorted(Figure().canvas.get_supported_filetypes()))


def check_writable(path: str | Path, label: str, *, figure: bool = False) -> Path:
    """Raise ``ValueError`` (one line, naming ``label``) unless ``path`` can be written.

    Creates the missing parent directories (as writing would) and probes the directory with a
    temporary file. With ``figure``, the suffix must be a format of :func:`figure_formats`.
    """
    target = Path(path)
    if figure:
        suffix = target.suffix.lower().lstrip(".")
        if suffix not in figure_formats():
            raise ValueError(f"{label} {target}: unknown figure format {target.suffix or '(no suffix)'!r}; "
                             f"use one of .png, .pdf, .svg")  # fmt: skip
    if target.is_dir():
        raise ValueError(f"{label} {target}: is a directory")
    blocker = next((p for p in target.parents if p.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise ValueError(f"{label} {target}: {blocker} is a file, not a directory")
    if target.exists() and not os.access(target, os.W_OK):
        raise ValueError(f"{label} {target}: the file is not writable")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=target.parent, prefix=f".{target.name}.", suffix=".probe"):
            pass
    except OSError as exc:
        raise ValueError(f"{label} {target}: cannot write there ({exc.strerror or exc})") from None
    return target


def _replace_into(target: Path, write) -> Path:
    """``write(temporary_path)``, then rename it to ``target``; the temporary file never stays."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with _interrupt.writing():
        handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix)
        os.close(handle)
        try:
            write(temporary)
            os.replace(temporary, target)
        except BaseException:
            if os.path.exists(temporary):
                os.unlink(temporary)
            raise
    return target


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` whole (see the module docstring)."""
    return _replace_into(Path(path), lambda temporary: Path(temporary).write_text(text))


def save_figure(fig, path: str | Path, **savefig_kwargs) -> Path:
    """``fig.savefig`` into ``path`` whole; the format is the suffix's."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or None
    return _replace_into(target, lambda temporary: fig.savefig(temporary, format=fmt, **savefig_kwargs))


def strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` and NumPy scalars and arrays
    made Python numbers and lists, recursively through dicts, lists and tuples."""
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def to_json(value: Any, *, indent: int | None = 1) -> str:
    """Standard JSON of ``value`` (non-finite numbers as ``null``; see :func:`strict`)."""
    return json.dumps(strict(value), indent=indent, allow_nan=False)
