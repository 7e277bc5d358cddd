"""Progress: log lines with count, rate and ETA when the stream is not a terminal."""
import io

from modular_pkm.support.progress import format_duration, progress


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_log_lines_on_a_non_terminal_stream():
    out, clock = io.StringIO(), FakeClock()
    from modular_pkm.support.progress import Progress

    with Progress(200, "designs", unit="design", stream=out, interval=10.0, clock=clock) as bar:
        for _ in range(40):            # 40 in 5 s: no line yet (interval 10 s)
            clock.t += 0.125
            bar.update()
        assert out.getvalue() == ""
        for _ in range(40):            # 80 in 10 s: a line, 8 design/s, 120 left -> 15 s
            clock.t += 0.125
            bar.update()
        clock.t += 30.0                # slower: 100 in 40 s, 2.5 design/s, 100 left -> 40 s
        bar.update(20)
    lines = out.getvalue().splitlines()
    assert lines[0] == "modular-pkm: designs 80/200 (40.0%), 8 design/s, ETA 15s"
    assert lines[1] == "modular-pkm: designs 100/200 (50.0%), 2.5 design/s, ETA 40s"
    assert lines[2] == lines[1]        # close() reports where it stopped
    assert len(lines) == 3


def test_final_line_says_done_and_no_bar_characters():
    out, clock = io.StringIO(), FakeClock()
    from modular_pkm.support.progress import Progress

    bar = Progress(3, "poses", unit="pose", stream=out, interval=1e9, clock=clock)
    clock.t += 90.0
    bar.update(3)
    bar.close()
    bar.close()                       # once only
    assert out.getvalue() == "modular-pkm: poses 3/3 (100.0%), 0.0333 pose/s, done in 1m30s\n"
    assert "\r" not in out.getvalue()


def test_disabled_or_empty_is_silent():
    out = io.StringIO()
    with progress(10, "x", stream=out, enabled=False) as bar:
        bar.update(10)
    with progress(0, "x", stream=out) as bar:
        pass
    assert out.getvalue() == ""


def test_format_duration():
    assert [format_duration(s) for s in (4.25, 59, 75, 3700)] == ["4.2s", "59s", "1m15s", "1h01m"]


def test_cached_items_are_counted_but_not_in_the_rate():
    out, clock = io.StringIO(), FakeClock()
    from modular_pkm.support.progress import Progress

    with Progress(10, "designs", unit="design", stream=out, interval=1e9, clock=clock) as bar:
        bar.skip(6)
        clock.t += 8.0
        bar.update(2)                  # 2 computed in 8 s: 0.25 design/s, 2 left -> 8 s
        assert bar.line() == "modular-pkm: designs 8/10 (80.0%), 6 from cache, 0.25 design/s, ETA 8.0s"
        bar.skip(2)
    assert out.getvalue() == "modular-pkm: designs 10/10 (100.0%), 8 from cache, 0.25 design/s, done in 8.0s\n"
    out = io.StringIO()
    with Progress(4, "designs", stream=out, interval=1e9, clock=clock) as bar:
        bar.skip(4)
    assert out.getvalue() == "modular-pkm: designs 4/4 (100.0%), 4 from cache, done in 0.0s\n"
