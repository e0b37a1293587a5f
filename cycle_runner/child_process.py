"""Helper processes of a run: started with ``python -m MODULE``, fed length-prefixed pickles
on their stdin, answering on their stdout, dying with the run.

Used by the log writer (cycle_runner.log_writer). A child started by :func:`start` runs
:func:`serve_setup` first: it is then below the run's priority
(``os.nice``), in its own session (Ctrl-C is the run's to handle) and, on Linux, killed with
its parent (``PR_SET_PDEATHSIG``); its first message is the parent's ``sys.path``, so the
pickles that name the caller's modules load there.
"""
from __future__ import annotations

import ctypes
import os
import pickle
import signal
import struct
import subprocess
import sys
from typing import BinaryIO

_PR_SET_PDEATHSIG = 1
_LEN = struct.Struct("<Q")


def send(f: BinaryIO, obj) -> None:
    """One message: its pickle's length (uint64, little-endian), then the pickle."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(_LEN.pack(len(data)))
    f.write(data)
    f.flush()


def receive_bytes(f: BinaryIO) -> bytes | None:
    """The next message's pickle, or None at the end of the stream."""
    head = f.read(_LEN.size)
    if len(head) < _LEN.size:
        return None
    size = _LEN.unpack(head)[0]
    data = f.read(size)
    if len(data) < size:
        raise EOFError("a helper process's pipe closed mid-message")
    return data


def receive(f: BinaryIO):
    """The next message, unpickled, or None at the end of the stream."""
    data = receive_bytes(f)
    return None if data is None else pickle.loads(data)


def start(module: str) -> subprocess.Popen:
    """``python -m module PARENT_PID`` with pipes on stdin and stdout, sent ``sys.path``."""
    proc = subprocess.Popen([sys.executable, "-m", module, str(os.getpid())],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, start_new_session=True)
    send(proc.stdin, list(sys.path))
    return proc


def serve_setup(parent_pid: int, niceness: int) -> tuple[BinaryIO, BinaryIO] | None:
    """In the child: ignore SIGINT, die with the parent, lower the priority by ``niceness``,
    take the parent's sys.path; returns (requests, answers) streams, or None when the parent
    is gone already or sent nothing."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):        # not Linux: the child may outlive a killed run
        pass
    if os.getppid() != parent_pid:           # the run died before prctl took effect
        return None
    try:
        os.nice(niceness)
    except (OSError, AttributeError):
        pass
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr                  # stdout carries the answers only
    path_list = receive(stdin)
    if path_list is None:
        return None
    sys.path[:] = path_list
    return stdin, stdout
