"""Outputs are written safely: files whole or not at all, streams written through, ``-`` is
standard output, and a failed write is an error that keeps what was there
(:mod:`jaxtraj._output`, the CLI's exit status 4)."""

from __future__ import annotations

import errno
import json
import os
import stat
import subprocess
import sys
import textwrap
import threading

import pytest

from jaxtraj import _output
from jaxtraj._output import OutputError, check_writable, data_on_stdout, write_text
from jaxtraj.cli import EXIT_OK, EXIT_OUTPUT, EXIT_USAGE, main


def _reader(fifo, into: list, *, read: bool = True):
    """A thread that opens ``fifo`` for reading, then reads it to the end (or closes it at once)."""

    def run():
        with open(fifo, "rb") as handle:
            into.append(handle.read() if read else b"")

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_a_file_is_replaced_whole_with_the_permissions_open_would_give(tmp_path):
    target = tmp_path / "out" / "r.json"
    write_text(target, "first")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask  # not the temporary file's 0600
    target.chmod(0o640)
    write_text(target, "second")
    assert target.read_text() == "second" and stat.S_IMODE(target.stat().st_mode) == 0o640  # kept
    assert sorted(p.name for p in target.parent.iterdir()) == ["r.json"]  # no temporary file stays


def test_a_fifo_is_written_through_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    got: list[bytes] = []
    thread = _reader(fifo, got)
    assert check_writable(fifo, "--json") == fifo
    write_text(fifo, '{"a": 1}')
    thread.join(10)
    assert got == [b'{"a": 1}']
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.json"]  # check_writable probed nothing


def test_a_closed_pipe_is_an_error(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    thread = _reader(fifo, [], read=False)  # the reader leaves without reading
    with pytest.raises(OutputError, match=f"cannot write {fifo}: Broken pipe"):
        write_text(fifo, "x" * (1 << 20))  # more than a pipe buffer holds
    thread.join(10)


def test_dash_is_standard_output_and_other_lines_go_to_standard_error(capsys):
    assert str(check_writable("-", "--json")) == "-"
    with pytest.raises(ValueError, match="--plot -: a figure needs a file name"):
        check_writable("-", "--plot", figure=True)
    with data_on_stdout():
        print("progress")
        write_text("-", "data\n")
    out = capsys.readouterr()
    assert out.out == "data\n" and out.err == "progress\n"


def test_a_full_target_is_an_error_and_keeps_the_old_file(tmp_path):
    """A file-size limit stands in for a full disk: the write fails part-way (EFBIG)."""
    target = tmp_path / "r.json"
    target.write_text("old")
    code = textwrap.dedent(f"""
        import resource, signal, sys
        from jaxtraj._output import OutputError, write_text
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))
        try:
            write_text({str(target)!r}, "x" * 100_000)
        except OutputError as exc:
            print(exc)
            sys.exit(4)
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 4, run.stderr
    assert run.stdout.strip() == f"cannot write {target}: File too large"
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_cli_json_to_standard_output(capsys):
    rc = main(["path", "--world", "simple2", "--json", "-"])
    out = capsys.readouterr()
    assert rc == EXIT_OK
    assert json.loads(out.out)["algorithm"]  # the JSON alone is on standard output
    assert "simple2:" in out.err and "wrote" not in out.err


def test_cli_failed_write_is_one_line_and_exit_4(tmp_path, monkeypatch, capsys):
    target = tmp_path / "path.json"
    target.write_text("old")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(_output.os, "fsync", full)  # the disk fills as the file is written
    rc = main(["path", "--world", "simple2", "--json", str(target)])
    err = capsys.readouterr().err.strip()
    assert rc == EXIT_OUTPUT
    assert err == f"jaxtraj: error: cannot write {target}: No space left on device"
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["path.json"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["worlds", "generate", "--family", "columns", "--seeds", "1", "--out", "-"], "--out -: worlds are written"),
        (["study", "--suite", "columns", "--out", "-"], "--out -: a study writes a directory"),
    ],
)
def test_directories_are_not_standard_output(argv, message, capsys):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == EXIT_USAGE and message in err and err.count("\n") == 0
