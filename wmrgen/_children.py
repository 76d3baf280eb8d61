"""Child processes that end with the command, and SIGTERM as an orderly stop.

Every compiler (and tool) wmrgen starts goes through :func:`run_child`, which
keeps the process in one registry until it has exited. When the command is
stopped (Ctrl-C, or SIGTERM from a job system or ``kill``), :func:`stop_children`
kills what is still running, also the compilers that worker threads wait on,
and :func:`stops_in_order` turns SIGTERM into :class:`Terminated`, an
exception like KeyboardInterrupt: the ``finally`` blocks and context managers
of the writers then remove their staging files and folders, where SIGTERM's
default action would have left them behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from contextlib import contextmanager

from .errors import Terminated

_running: set[subprocess.Popen] = set()
_lock = threading.RLock()  # re-entered by a signal handler while the main thread holds it


def run_child(command: list[str], **options) -> subprocess.CompletedProcess:
    """``subprocess.run(command, **options)`` (``check`` is not taken: read the return
    code), the process known to
    :func:`stop_children` while it runs; it is killed when this call is interrupted."""
    timeout, data = options.pop("timeout", None), options.pop("input", None)
    if data is not None:
        options["stdin"] = subprocess.PIPE
    if options.pop("capture_output", False):
        options.update(stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # a process group of its own: a compiler driver's own children (cc1, as, ld) are
    # killed with it
    process = subprocess.Popen(command, process_group=0, **options)
    with _lock:
        _running.add(process)
    try:
        stdout, stderr = process.communicate(data, timeout=timeout)
    except BaseException:
        _kill(process)
        process.wait()
        raise
    finally:
        with _lock:
            _running.discard(process)
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)


#: How long a child may take to end after SIGTERM before it is killed [s]: a compiler
#: driver then removes its temporary files and ends its own children (cc1, as).
GRACE = 2.0


def _signal_group(process: subprocess.Popen, number: int) -> None:
    try:
        os.killpg(process.pid, number)
    except OSError:  # exited meanwhile
        pass


def _end(processes) -> None:
    """SIGTERM to each process group, then SIGKILL to those still running after GRACE."""
    for process in processes:
        _signal_group(process, signal.SIGTERM)
    for process in processes:
        try:
            process.wait(timeout=GRACE)
        except subprocess.TimeoutExpired:
            _signal_group(process, signal.SIGKILL)


def _kill(process: subprocess.Popen) -> None:
    _end([process])


def stop_children() -> None:
    """End every child started through :func:`run_child` that is still running, and
    the processes it started."""
    with _lock:
        running = list(_running)
    _end(running)


def _on_sigterm(signum, frame) -> None:
    stop_children()
    raise Terminated()


def _on_sigint(signum, frame) -> None:
    stop_children()
    raise KeyboardInterrupt()


@contextmanager
def stops_in_order():
    """Within the block SIGTERM raises :class:`Terminated` and Ctrl-C KeyboardInterrupt
    (in the main thread, where Python runs signal handlers), each after killing the
    children; the handlers before are put back after. Outside the main thread nothing
    changes, nor for a signal whose handler the caller has set."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    ours = {signal.SIGTERM: (signal.SIG_DFL, _on_sigterm),
            signal.SIGHUP: (signal.SIG_DFL, _on_sigterm),  # the terminal closed
            signal.SIGINT: (signal.default_int_handler, _on_sigint)}
    before = {number: signal.getsignal(number) for number in ours}
    for number, (default, handler) in ours.items():
        if before[number] is default:
            signal.signal(number, handler)
    try:
        yield
    finally:
        for number, handler in before.items():
            signal.signal(number, handler)
