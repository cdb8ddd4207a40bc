"""Exit statuses a script can trust, and the signals that end a run (SIGINT, SIGTERM) as a ROS user expects.

One table for every transport; `refiner --help` and docs/ros.md print it. A bag run reports what its
input lost (status 3) or that nothing in it was usable (4); a signal ends a bag run with 128 + signum.
The live transports (DDS, rclpy) end on SIGINT or SIGTERM as rclpy nodes do, so `ros2 launch` sees a
clean 0 when the shutdown was clean.
"""
from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from enum import IntEnum


class ExitStatus(IntEnum):
    """The refiner's exit statuses (`refiner; echo $?`)."""

    OK = 0              # clean run: every input message was read and used
    ERROR = 1           # bad configuration, input path or output path, or a crash mid-run
    USAGE = 2           # bad command line (argparse), or the transport asked for is not available
    SALVAGED = 3        # output written, but the input was damaged or messages were lost (the summary says which)
    NOTHING_USABLE = 4  # the input held nothing usable: not a bag, no usable camera or calibration, no frame
    SIGINT = 130        # bag run stopped by Ctrl-C (SIGINT); the output bag holds every finished window
    SIGTERM = 143       # bag run stopped by `kill` (SIGTERM); as for SIGINT


EXIT_TABLE = """\
exit status:
  0    clean run (a live transport stopped by SIGINT/SIGTERM with a clean shutdown is clean too)
  1    error: bad configuration, input or output path, or a crash mid-run (a valid partial bag is kept)
  2    bad command line, or the transport asked for is not available (no rclpy)
  3    output written, but the input had to be salvaged (truncated or corrupt chunks, undecodable or
       dropped messages, a camera's topics missing); the summary and the last /diagnostics say what was lost
  4    nothing usable in the input: not a readable bag, no usable camera or calibration, no frame assembled
  130  bag run stopped by SIGINT (Ctrl-C); 143: by SIGTERM. The output bag holds every finished window.
"""


class Stopped(KeyboardInterrupt):
    """SIGTERM (or SIGINT) unwinding the run like Ctrl-C does; `signum` says which signal it was."""

    def __init__(self, signum: int):
        super().__init__(f"signal {signum}")
        self.signum = signum


def signal_of(exc: BaseException) -> int:
    """The signal behind a KeyboardInterrupt: SIGTERM for `Stopped(SIGTERM)`, else SIGINT."""
    return getattr(exc, "signum", signal.SIGINT)


def status_of_signal(signum: int) -> ExitStatus:
    return ExitStatus.SIGTERM if signum == signal.SIGTERM else ExitStatus.SIGINT


def _raise_stopped(signum, _frame) -> None:
    raise Stopped(signum)


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt and SIGTERM raises `Stopped`, whatever disposition the process inherited.

    A background shell starts its children with SIGINT ignored, and Python then installs no Ctrl-C handler;
    rclpy nodes handle SIGINT themselves, and so does the refiner. The previous handlers come back on exit
    (the refiner's `main` also runs inside test processes). Outside the main thread nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, h) for s, h in ((signal.SIGINT, signal.default_int_handler),
                                                    (signal.SIGTERM, _raise_stopped))}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def live_losses(pipeline, decode_errors: int = 0) -> list[str]:
    """What a live run (DDS, rclpy) lost, for its exit status (3 when any): samples that did not decode,
    messages the pipeline dropped, frames out of order, windows dropped because the worker fell behind."""
    lost = [f"{decode_errors} samples did not decode"] * bool(decode_errors)
    lost += [f"{pipeline.assembler.problem_text[key]} ({count} frames)" for key, count in pipeline.assembler.problems.items()]
    lost += [f"{pipeline.stats.out_of_order} frames out of stamp order dropped"] * bool(pipeline.stats.out_of_order)
    lost += [f"{pipeline.worker.dropped} windows dropped (the worker fell behind)"] * bool(pipeline.worker.dropped)
    return lost


def live_status(lost: list[str], log) -> ExitStatus:
    """0 for a live run that lost nothing (a signal is its normal end), else 3; each loss is logged."""
    for item in lost:
        log.warning("lost: %s", item)
    return ExitStatus.SALVAGED if lost else ExitStatus.OK
