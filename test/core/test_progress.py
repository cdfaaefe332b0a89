"""The progress line of run_game and simulate."""
import io

from nash_cl_ros.core.results.progress import ProgressLine, progress_text


def test_text_has_time_rate_eta_and_the_worst_errors():
    text = progress_text(2.0, 10.0, 1.0, [1e-3, -5e-3], [None, 0.25])
    assert "t =   2.000 / 10 s" in text
    assert "2.00x real time" in text and "ETA   4.0 s" in text
    assert "worst delta 5.00e-03" in text and "worst |Wc-W*| 2.50e-01" in text


def test_in_place_on_a_terminal_and_silent_elsewhere():
    stream = io.StringIO()
    line = ProgressLine(stream, period=0.0, enabled=True)
    line.show("a")
    line.show("b")
    line.done()
    assert stream.getvalue() == "\r\033[Ka\r\033[Kb\n"
    piped = io.StringIO()
    quiet = ProgressLine(piped)  # StringIO is not a terminal
    quiet.show("a")
    quiet.done()
    assert not quiet.enabled and piped.getvalue() == ""
