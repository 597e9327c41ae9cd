"""Output files: checked before a run, written whole or not at all, strict JSON.

* :func:`check_writable` finds an output that cannot be written before any work starts (a
  missing permission, a directory in the way, a figure format matplotlib cannot write), so a
  long run is never lost at its end.
* :func:`write_text` and :func:`save_figure` write a regular file (or a new path) to a temporary
  file beside it and rename it into place (atomic on POSIX), holding off a forced exit on Ctrl-C
  meanwhile (:func:`jaxtraj._interrupt.writing`): the file is either the complete new one or the
  old one. A device, a FIFO or a process substitution (``>(jq .)``: ``/dev/fd/N``, a pipe) is
  written through, never replaced; ``-`` is standard output (:data:`STDOUT`), and
  :func:`data_on_stdout` sends what else a command prints to standard error meanwhile.
* A failed or short write (a full disk, a closed pipe, a file-size limit) raises
  :class:`OutputError`, one line naming the target and the reason; what was there is kept.
* :func:`to_json` writes standard JSON (RFC 8259): non-finite numbers (an obstacle-free
  world's infinite clearance, a measure that does not exist) become ``null``, which every
  strict parser (JavaScript's ``JSON.parse``) reads; Python's default would write ``Infinity``.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TextIO

import numpy as np

from . import _interrupt

__all__ = [
    "STDOUT",
    "OUTPUT_SCHEMA",
    "OutputError",
    "SCHEMA_VERSION",
    "check_writable",
    "data_on_stdout",
    "figure_formats",
    "save_figure",
    "strict",
    "schema_id",
    "to_json",
    "write_text",
]

#: the JSON Schema (draft 2020-12) of the files ``jaxtraj solve``, ``plan`` and ``path`` write
#: with ``--json``; every field is described there, and ``tests/test_schema.py`` validates real
#: outputs against it
OUTPUT_SCHEMA = Path(__file__).resolve().parent / "schemas" / "output.schema.json"
#: raised when a field is removed or changes its meaning; new fields keep the number
SCHEMA_VERSION = 1

#: the output name that means standard output
STDOUT = "-"
_DATA_STREAMS: list[TextIO] = []  # the standard output kept for data, innermost last (data_on_stdout)


class OutputError(OSError):
    """An output could not be written whole (a full disk, a closed pipe); the message is one
    line naming the target and the reason."""


@contextlib.contextmanager
def data_on_stdout() -> Iterator[None]:
    """Keep standard output for the outputs named :data:`STDOUT` while the block runs: what
    else prints to standard output (progress, ``wrote ...``) goes to standard error meanwhile."""
    _DATA_STREAMS.append(sys.stdout)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _DATA_STREAMS.pop()


def _is_stream(target: Path) -> bool:
    """Whether ``target`` exists and is neither a regular file nor a directory: a device, a FIFO
    or a socket (``/dev/fd/N`` of a process substitution is a pipe), written through."""
    try:
        mode = target.stat().st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def figure_formats() -> tuple[str, ...]:
    """File suffixes (without the dot) that matplotlib can write, e.g. ``png``, ``pdf``, ``svg``."""
    from matplotlib.figure import Figure

    return tuple(sorted(Figure().canvas.get_supported_filetypes()))


def check_writable(path: str | Path, label: str, *, figure: bool = False) -> Path:
    """Raise ``ValueError`` (one line, naming ``label``) unless ``path`` can be written.

    ``-`` (standard output) and an existing device or FIFO need only be writable. For a file,
    creates the missing parent directories (as writing would) and probes the directory with a
    temporary file. With ``figure``, the suffix must be a format of :func:`figure_formats`
    (a figure is not written to standard output).
    """
    target = Path(path)
    if str(target) == STDOUT:
        if figure:
            raise ValueError(f"{label} -: a figure needs a file name ending in its format (.png, .pdf, .svg)")
        return target
    if figure:
        suffix = target.suffix.lower().lstrip(".")
        if suffix not in figure_formats():
            raise ValueError(f"{label} {target}: unknown figure format {target.suffix or '(no suffix)'!r}; "
                             f"use one of .png, .pdf, .svg")  # fmt: skip
    if target.is_dir():
        raise ValueError(f"{label} {target}: is a directory")
    if _is_stream(target):
        if not os.access(target, os.W_OK):
            raise ValueError(f"{label} {target}: not writable")
        return target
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


def _failed(target: Path | str, exc: OSError) -> OutputError:
    name = "standard output" if str(target) == STDOUT else str(target)
    return OutputError(f"cannot write {name}: {exc.strerror or exc}")


def _write(target: Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Write to ``target`` by its kind: standard output, a stream written through, or a file
    replaced whole (:func:`_replace_into`); ``write(binary_file)`` writes the content."""
    try:
        if str(target) == STDOUT:
            stream = _DATA_STREAMS[-1] if _DATA_STREAMS else sys.stdout
            try:
                stream.flush()
                binary = getattr(stream, "buffer", None)
                if binary is None:  # a notebook's stream takes text only
                    held = io.BytesIO()
                    write(held)
                    stream.write(held.getvalue().decode())
                    stream.flush()
                else:
                    write(binary)
                    binary.flush()
            except BrokenPipeError:  # the reader has gone: nothing more reaches it, at exit neither
                with contextlib.suppress(OSError, ValueError):
                    os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())
                raise
        elif _is_stream(target):
            with _interrupt.writing(), open(target, "wb") as handle:
                write(handle)
        else:
            _replace_into(target, write)
    except OSError as exc:
        raise _failed(target, exc) from None
    return target


def _replace_into(target: Path, write: Callable[[IO[bytes]], object]) -> Path:
    """``write`` a temporary file beside ``target``, then rename it to ``target``; the temporary
    file never stays, and ``target`` keeps its old content unless the whole new one is written."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with _interrupt.writing():
        handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix)
        try:
            os.fchmod(handle, _mode_for(target))  # mkstemp's is 0600
            with os.fdopen(handle, "wb") as out:
                write(out)
                out.flush()
                os.fsync(out.fileno())
            os.replace(temporary, target)
        except BaseException:
            if os.path.exists(temporary):
                os.unlink(temporary)
            raise
    return target


def _mode_for(target: Path) -> int:
    """The permissions a file written to ``target`` gets: the old file's where there is one,
    else what ``open`` would give a new file (``0o666`` less the umask)."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole: a file, a stream or ``-`` (see the module
    docstring). Raises :class:`OutputError` where the write fails."""
    data = text.encode()
    return _write(Path(path), lambda out: out.write(data))


def save_figure(fig, path: str | Path, **savefig_kwargs) -> Path:
    """``fig.savefig`` into ``path`` whole (a file or a stream); the format is the suffix's.
    Raises :class:`OutputError` where the write fails."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or None
    return _write(target, lambda out: fig.savefig(out, format=fmt, **savefig_kwargs))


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


def schema_id(kind: str) -> str:
    """The ``schema`` field of a ``--json`` file of ``kind`` (``"solve"``, ``"plan"``, ``"path"``)."""
    return f"jaxtraj.{kind}/{SCHEMA_VERSION}"


def to_json(value: Any, *, indent: int | None = 1) -> str:
    """Standard JSON of ``value`` (non-finite numbers as ``null``; see :func:`strict`)."""
    return json.dumps(strict(value), indent=indent, allow_nan=False)
