"""Run one entry point's ``main`` N times in this process, each ended by SIGINT or SIGTERM
(alternately) at a seeded random moment once its signal handler is installed: run i in the i-th of
N equal slices of the first second (node construction, spec wait, spinning with data flowing).
Prints ``run <i> <signal> -> <exit code>`` per run; any exception escapes with its traceback (the
test fails on it).

    python shutdown_loop.py MODULE N SEED [ARG ...]     (ARG: the entry point's argv)
"""

import importlib
import os
import signal
import sys
import threading
import time

import numpy as np

from tactile_common.stop_signals import enable_stack_dump

enable_stack_dump()     # the test asks a loop that does not end for its stacks (SIGUSR1)


def signal_when_ready(sig, delay_s, done):
    """Send ``sig`` to this process ``delay_s`` after a non-default handler is installed."""
    while not done.is_set():
        if signal.getsignal(sig) not in (signal.SIG_DFL, signal.default_int_handler, None):
            break
        time.sleep(0.005)
    end = time.monotonic() + delay_s
    while not done.is_set() and time.monotonic() < end:
        time.sleep(0.005)
    if not done.is_set():
        os.kill(os.getpid(), sig)


def main():
    module, n, seed, argv = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
    entry = importlib.import_module(module).main
    rng = np.random.default_rng(seed)
    for i in range(n):
        sig = signal.SIGINT if i % 2 == 0 else signal.SIGTERM
        done = threading.Event()
        delay = (i + float(rng.uniform())) / n     # stratified: N runs cover the whole second
        t = threading.Thread(target=signal_when_ready, args=(sig, delay, done))
        t.start()
        started = time.monotonic()
        if module.endswith('replay'):
            code = entry([module] + argv)
        else:
            code = entry(argv)
        done.set()
        t.join()
        print(f'run {i} {signal.Signals(sig).name} -> {code} ({time.monotonic() - started:.2f} s)',
              flush=True)


if __name__ == '__main__':
    main()
