"""A pytest plugin for nbval: a kernel that dies while it starts is started again (up to 3 times).

Load it with ``pytest -p minigps_book.nbval_retry --nbval ...``; the book's own test suite does
(``tests/test_book.py``), because it runs two nbval sessions at once (solutions strict, chapters
lax), and so starts about thirty kernels in two processes side by side.

Why a kernel can die before it answers: jupyter_client picks a kernel's five TCP ports by binding
a socket to port 0 and closing it again, and only then starts the kernel, which binds them. Its
port cache keeps one process from handing out a port twice, but nothing stops another process from
taking that port in between (jupyter_client issue 487). The kernel then fails to bind, exits, and
nbval reports "Kernel died before replying to kernel_info" on every cell of that notebook. This
happened once on CI (one notebook of fifteen, after 5 minutes of runs under load).

A retry starts a fresh kernel manager, with fresh ports: nbval shuts the dead kernel down and its
ports go back to the cache. The kernel's stderr, which nbval sends to /dev/null, is kept in a
temporary file while it starts; its last lines are printed in the run's summary for each retry and put in the error
when the last attempt fails too, so that a kernel that dies for another reason says why.
"""
import os
import tempfile
import time

import nbval.kernel

ATTEMPTS = 3
RESTARTS = []  # what each retry saw, printed in the run's summary (pytest captures stderr)
_original_start = nbval.kernel.start_new_kernel


def _tail(path, n=15):
    try:
        with open(path, errors="replace") as fh:
            return "".join(fh.readlines()[-n:]).rstrip()
    except OSError:
        return ""


def start_new_kernel(*args, **kwargs):
    """nbval's ``start_new_kernel``, tried up to ``ATTEMPTS`` times; same arguments, same result."""
    for attempt in range(1, ATTEMPTS + 1):
        fd, log = tempfile.mkstemp(prefix="nbval-kernel-", suffix=".stderr")
        os.close(fd)
        with open(log, "w") as stderr:
            try:
                # the kernel's stderr goes to our file while it starts (nbval: /dev/null)
                result = _original_start(*args, **{**kwargs, "stderr": stderr})
            except RuntimeError as err:
                said = _tail(log)
                os.unlink(log)
                if attempt == ATTEMPTS:
                    raise RuntimeError(f"{err} (kernel failed to start {ATTEMPTS} times; its "
                                       f"stderr the last time:\n{said or '(empty)'})") from err
                RESTARTS.append(f"kernel died while starting ({err}); attempt {attempt} of "
                                f"{ATTEMPTS}, trying again. Its stderr:\n{said or '(empty)'}")
                time.sleep(0.5 * attempt)
                continue
        os.unlink(log)  # the running kernel keeps its open handle; the name is not needed
        return result


def pytest_configure(config):
    # nbval's RunningKernel looks start_new_kernel up in its module at each notebook
    nbval.kernel.start_new_kernel = start_new_kernel


def pytest_terminal_summary(terminalreporter):
    if RESTARTS:
        terminalreporter.section("kernels started again (minigps_book.nbval_retry)")
        for said in RESTARTS:
            terminalreporter.write_line(said)


def pytest_unconfigure(config):
    nbval.kernel.start_new_kernel = _original_start
