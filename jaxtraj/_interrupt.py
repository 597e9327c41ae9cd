"""Ctrl-C as a request to stop, not an exception thrown into whatever code runs.

:func:`sigint_requests_stop` (used by the command line) replaces Python's SIGINT handler:

* the first Ctrl-C sets the request (:func:`requested`). IPOPT stops at its next iteration
  (intermediate callback, status ``User_Requested_Stop``), the refinement loop and the study
  grid before their next solve (stop reason ``"interrupted"``), and the caller reports what was
  finished;
* code that cannot look at the request (the grid search, a JIT compilation) is not waited for:
  if the program has not finished ``grace_s`` seconds after the Ctrl-C, a watcher thread prints
  one line and ends the process with status 130. A second Ctrl-C does so at once.

The watcher hears the signal through :func:`signal.set_wakeup_fd`, which Python's C-level
handler writes to at once, even while the main thread is inside compiled code that holds the
GIL for seconds; the Python-level handler alone would run only when that code returns.

Files are written through :func:`writing`, which the watcher waits for before it ends the
process, so no output is left half-written.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading
from collections.abc import Iterator

__all__ = ["requested", "request", "clear", "sigint_requests_stop", "writing", "EXIT_INTERRUPTED"]

#: the exit status of an interrupted command (128 + SIGINT)
EXIT_INTERRUPTED = 130

_requested = threading.Event()
_writing = threading.RLock()


def requested() -> bool:
    """Whether a stop has been requested (by Ctrl-C under :func:`sigint_requests_stop`, or :func:`request`)."""
    return _requested.is_set()


def request() -> None:
    """Request a stop, as a Ctrl-C would."""
    _requested.set()


def clear() -> None:
    """Withdraw a stop request."""
    _requested.clear()


@contextlib.contextmanager
def writing() -> Iterator[None]:
    """Hold off a forced exit while output files are written."""
    with _writing:
        yield


def _force_exit(message: str) -> None:
    with _writing:  # never end the process in the middle of writing a file
        try:
            sys.stderr.write(message + "\n")
            sys.stderr.flush()
        finally:
            os._exit(EXIT_INTERRUPTED)


def _next_sigint(reader: socket.socket, timeout: float | None) -> bool:
    """Wait for a SIGINT byte on the wakeup socket; False on timeout or when it is closed."""
    while True:
        try:
            reader.settimeout(timeout)
            data = reader.recv(1)
        except (TimeoutError, OSError):  # OSError: closed by the main thread
            return False
        if not data:
            return False
        if data[0] == signal.SIGINT:  # the wakeup fd carries every handled signal's number
            return True


def _watch(reader: socket.socket, grace_s: float, message: str, done: threading.Event) -> None:
    if not _next_sigint(reader, None):
        return
    _requested.set()
    second = _next_sigint(reader, grace_s)
    if not done.is_set():
        _force_exit(message.replace("interrupted", "interrupted twice") if second else message)


@contextlib.contextmanager
def sigint_requests_stop(*, grace_s: float = 3.0, message: str = "interrupted") -> Iterator[None]:
    """While active, Ctrl-C requests a stop (see the module docstring); main thread only.

    Args:
        grace_s: seconds the program gets to wind down after a Ctrl-C before it is ended.
        message: the one line printed (to stderr) when the watcher ends the process.
    """
    clear()
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    done = threading.Event()
    previous_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    previous_handler = signal.signal(signal.SIGINT, lambda signum, frame: _requested.set())
    watcher = threading.Thread(target=_watch, args=(reader, grace_s, message, done), daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        signal.signal(signal.SIGINT, previous_handler)
        signal.set_wakeup_fd(previous_fd)
        writer.close()
        reader.close()
