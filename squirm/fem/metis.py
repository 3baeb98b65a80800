"""METIS's nested dissection in a child process of its own.

METIS traps SIGTERM (and SIGABRT) while it runs: GKlib's handler ``longjmp``s out of whatever
the signal interrupted, ``malloc`` included, and METIS returns an error.  A SIGTERM that lands
mid-ordering (``squirm run`` takes it as "finish the step, close the file") can thus leave the
heap's lock taken, so that the process sleeps for ever in its next ``malloc``, or the heap
broken, so that it segfaults: both seen (tests/test_ordering.py sends a stream of SIGTERMs
to a loop of orderings).  No handler of the parent's can help: the disposition is the whole
process's, and the signal goes to whichever thread does not block it.

So METIS runs here, in a child that blocks SIGINT and SIGTERM before it imports anything
(every thread it starts inherits the mask): the signals stay with the parent, whose handlers
see them as if no ordering ran.  The child is the same library with the same seed, so the
order is the one METIS gives in the parent.  It reads one graph at a time from its stdin and
writes its order to its stdout, one child per process for the life of the process (the
requests of several threads take turns), and ends at the end of its stdin, so it ends with
the parent, after a SIGKILL too.

The wire: ``(len(xadj), len(adj), len(vweights))`` as three int64, then the three arrays as
int64; back ``(0, n)`` and the ``n`` int64 of the order, or ``(1, n)`` and an ``n``-byte
message.  This module imports only the standard library at its top, so that the child can
block the signals first.
"""

from __future__ import annotations

import atexit
import os
import signal
import subprocess
import sys
import threading
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

_lock = threading.Lock()
_child: dict = {}  # "proc" (Popen), "pid" (the parent it belongs to: a fork starts its own)


class MetisError(RuntimeError):
    """METIS failed on a graph, or its child process ended."""


def _read(stream, n: int) -> bytes | None:
    """Exactly ``n`` bytes from ``stream``; None at end of file before the first byte."""
    parts, got = [], 0
    while got < n:
        b = stream.read(n - got)
        if not b:
            if got == 0:
                return None
            raise EOFError(f"end of file after {got} of {n} bytes")
        parts.append(b)
        got += len(b)
    return b"".join(parts)


def _start() -> subprocess.Popen:
    # -P: the script's directory (squirm/fem) stays off sys.path
    return subprocess.Popen([sys.executable, "-P", os.path.abspath(__file__)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, close_fds=True)


def _stop(proc: subprocess.Popen) -> None:
    for stream in (proc.stdin, proc.stdout):
        try:
            stream.close()
        except OSError:
            pass
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _exchange(proc: subprocess.Popen, arrays) -> np.ndarray:
    import numpy as np

    proc.stdin.write(np.array([len(a) for a in arrays], np.int64).tobytes())
    for a in arrays:
        proc.stdin.write(memoryview(a).cast("B"))
    proc.stdin.flush()
    head = _read(proc.stdout, 16)
    if head is None:
        raise EOFError("no answer")
    status, n = (int(v) for v in np.frombuffer(head, np.int64))
    body = _read(proc.stdout, 8 * n if status == 0 else n) if n else b""
    if status != 0:
        raise MetisError(f"METIS failed: {body.decode(errors='replace')}")
    return np.frombuffer(body, np.int64).copy()


def nested_dissection(xadj, adjncy, vweights) -> np.ndarray:
    """METIS's nested dissection of the graph ``(xadj, adjncy)`` (CSR, each edge both ways)
    with vertex weights ``vweights``, seed 0: the order, ``perm[k]`` the vertex eliminated
    k-th (``pymetis.nested_dissection``'s first output), computed in the child process."""
    import numpy as np

    arrays = [np.ascontiguousarray(a, dtype=np.int64) for a in (xadj, adjncy, vweights)]
    with _lock:
        for attempt in (0, 1):  # a child that has ended (killed, out of memory) is started again, once
            if _child.get("pid") != os.getpid():
                _child.update(proc=_start(), pid=os.getpid())
                atexit.register(_stop, _child["proc"])
            proc = _child["proc"]
            try:
                return _exchange(proc, arrays)
            except (BrokenPipeError, EOFError) as e:
                _child.clear()
                _stop(proc)
                if attempt:
                    raise MetisError(f"the METIS child process ended (exit code {proc.returncode})") from e
            except MetisError:
                raise
            except BaseException:  # an exception mid-exchange (KeyboardInterrupt): the wire is out of step
                _child.clear()
                _stop(proc)
                raise


def _serve() -> None:
    """The child: order each graph read from stdin until its end (signals blocked first)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    import numpy as np
    import pymetis

    r, w = sys.stdin.buffer, sys.stdout.buffer
    while (head := _read(r, 24)) is not None:
        try:
            arrays = [_read(r, 8 * int(k)) if k else b"" for k in np.frombuffer(head, np.int64)]
        except EOFError:
            return  # the parent ended mid-request
        if any(a is None for a in arrays):
            return
        xadj, adj, wt = (np.frombuffer(a, np.int64) for a in arrays)
        try:
            perm = np.asarray(pymetis.nested_dissection(pymetis.CSRAdjacency(xadj, adj), vweights=wt,
                                                        options=pymetis.Options(seed=0))[0], dtype=np.int64)
            out = np.array([0, len(perm)], np.int64).tobytes() + perm.tobytes()
        except Exception as e:  # reported to the parent, which raises it
            msg = repr(e).encode()
            out = np.array([1, len(msg)], np.int64).tobytes() + msg
        w.write(out)
        w.flush()


if __name__ == "__main__":
    _serve()
