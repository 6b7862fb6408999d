"""A translation worker process: long formulas are translated where a deadline or Ctrl-C can stop Spot.

Spot's translation runs in C++ and holds the interpreter: in-process, neither a signal nor a deadline reaches
it until it returns (minutes, for ``X X ... X a`` or a conjunction of six ``GF p | FG q``). Formulas longer than
:data:`IN_PROCESS_LENGTH` are therefore sent to one persistent child process (started on first use, its
start-up paid once); the parent waits in short polls, so Ctrl-C or the budget's deadline kill the child at
once, and the next long formula starts a fresh one. Short formulas (Owl's corpus: median length 12) take
milliseconds and stay in-process.
"""

from __future__ import annotations

import atexit
import os
import pickle
import select
import struct
import subprocess
import sys
import time
from typing import IO, Any

from ._budget import Budget

__all__ = ["IN_PROCESS_LENGTH", "serve", "start_translation_worker", "translate_in_worker"]

#: Formulas up to this length (``spot.length``) translate in-process.
IN_PROCESS_LENGTH = 40

_HEADER = struct.Struct("<Q")
_POLL_SECONDS = 0.05


def serve() -> None:
    """The child's loop: read a request (formula, aps, seconds, max_states), answer with the tables or the error."""
    from ._spot import parse_formula
    from ._translate import ldgba_tables_from_formula

    requests, answers = sys.stdin.buffer, os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed while translating goes to stderr, not into the answers
    while True:
        request = _read_message(requests)
        if request is None:
            return
        formula, aps, seconds, max_states = request
        try:
            budget = Budget(formula, seconds=seconds, max_states=max_states)
            answer: tuple[str, Any] = ("ok", ldgba_tables_from_formula(parse_formula(formula), aps, budget))
        except Exception as error:  # noqa: BLE001 — sent back, raised in the parent
            answer = ("error", error)
        _write_message(answers, answer)


class _Worker:
    process: subprocess.Popen | None = None

    @classmethod
    def start(cls) -> subprocess.Popen:
        if cls.process is None or cls.process.poll() is not None:
            command = [sys.executable, "-c", "from torchrl_ltl.automata._worker import serve; serve()"]
            cls.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                           stderr=subprocess.DEVNULL)  # fmt: skip
        return cls.process

    @classmethod
    def stop(cls) -> None:
        if cls.process is not None and cls.process.poll() is None:
            cls.process.kill()
            cls.process.wait()
        cls.process = None


atexit.register(_Worker.stop)


def start_translation_worker() -> float:
    """Start the worker for long formulas now rather than on the first one, and wait until it answers.

    The first long formula otherwise pays the start-up (a Python interpreter importing Spot and this
    package: about a second). Nothing happens when the worker already runs.

    Returns:
        The seconds it took (a few milliseconds when the worker was already running).

    Examples:
        >>> from torchrl_ltl.automata import start_translation_worker
        >>> start_translation_worker() >= 0.0
        True
    """
    start = time.perf_counter()
    translate_in_worker("G a", ("a",), Budget("G a", seconds=60.0))
    return time.perf_counter() - start


def translate_in_worker(formula: str, aps: tuple[str, ...], budget: Budget):
    """The LDGBA tables of ``formula``, computed in the worker process within ``budget``.

    Raises:
        TranslationBudgetError: the budget's seconds ran out (the worker is killed) or its states would be exceeded.
        KeyboardInterrupt: Ctrl-C while waiting (the worker is killed).
    """
    process = _Worker.start()
    try:
        _write_message(process.stdin, (formula, aps, budget.remaining(), budget.max_states))
        while not select.select([process.stdout], [], [], _POLL_SECONDS)[0]:
            if process.poll() is not None:
                raise RuntimeError(f"the translation worker stopped (exit status {process.returncode}).")
            if budget.remaining() <= 0:
                _Worker.stop()
                raise budget.out_of_time()
        answer = _read_message(process.stdout)
    except BaseException:
        _Worker.stop()  # interrupted or broken mid-answer: the next translation starts a fresh worker
        raise
    if answer is None:
        _Worker.stop()
        raise RuntimeError("the translation worker closed its answers.")
    kind, value = answer
    if kind == "error":
        raise value
    return value


def _write_message(stream: IO[bytes], value: Any) -> None:
    data = pickle.dumps(value)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _read_message(stream: IO[bytes]) -> Any:
    header = stream.read(_HEADER.size)
    if len(header) < _HEADER.size:
        return None
    (length,) = _HEADER.unpack(header)
    return pickle.loads(stream.read(length))
