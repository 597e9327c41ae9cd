"""Progress of long work: a plain line per step off a terminal, with the count, failures and ETA."""

import io

from jaxtraj._progress import Progress, format_duration, time_left


def test_durations_read_as_clock_time():
    assert format_duration(0) == "0:00" and format_duration(61.4) == "1:01"
    assert format_duration(3723) == "1:02:03" and format_duration(-5) == "0:00"


def test_time_left_is_the_mean_pace_times_the_steps_left():
    assert time_left(10.0, 2, 3) == 15.0 and time_left(5.0, 0, 3) == float("inf")


def test_plain_lines_off_a_terminal_count_failures_and_give_an_eta():
    stream = io.StringIO()  # not a terminal: no bar, no carriage returns
    progress = Progress(4, desc="study", unit="run", initial=1, failures=1, stream=stream)
    assert progress.eta_s() == float("inf")
    progress.step(label="a: ok")
    progress.step(failed=True, label="b: time_limit")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in stream.getvalue()
    assert lines[0].startswith("study: 2/4 runs, 1 failed,") and lines[0].endswith("(a: ok)")
    assert lines[1].startswith("study: 3/4 runs, 2 failed,") and "ETA 0:00" in lines[1]
    progress.close()
