"""A :class:`~vsc_bringup.bag.writer.BagWriter` that writes in a child process.

Why: the ``mcap`` writer is pure Python and costs about 10 us per message; at 1 kHz and ten
topics that is a sixth of the closed loop's time, spent in the loop's own process. Here the
loop's process only frames each message (topic index, log time, length, bytes) into a buffer
and hands the buffer to a child process through a pipe every ``batch_bytes``; the child owns
an ordinary ``BagWriter`` and writes on another core. The bag is the same file (tested).

Semantics, compared with ``BagWriter``:

* Start-up errors (a used or unwritable folder, a full disk) and ``add_topic`` /
  ``add_metadata`` errors are raised here, synchronously, as the same exception types.
* ``write`` never waits for the disk; a pipe that is full (the child behind) makes it wait,
  so memory stays bounded. A write error in the child (disk full) is raised as
  :class:`BagWriteError` by the next ``write``, ``maybe_flush`` or ``close``.
* ``counts`` and ``message_count`` count messages handed to the child; after ``close`` they
  are the child's counts of messages written. ``on_flush`` is called (in the caller's
  thread, from ``write``/``maybe_flush``) with the child's count of messages on disk.
* If this process dies (even by SIGKILL), the child sees the pipe close, writes what it was
  given and closes the bag: a complete bag, less the last unsent batch (at most
  ``batch_bytes``, about 30 ms at 1 kHz with the stack's topics).

The child is forked (a few milliseconds; ``spawn`` and ``forkserver`` would start an
interpreter and re-import the main module). Forked from a process that runs DDS threads, it
touches nothing of theirs: its first act is to close every inherited file descriptor but
its pipe and the standard streams, what it inherited is out of the garbage collector's reach
(the parent calls ``gc.freeze`` with the collector off just before the fork: a collection
in the child must not run the destructors of the parent's rclpy objects), and it runs only
this module and ``BagWriter``. (Once in three
full test runs here, 24 Dec. 2026, a child ended with SIGSEGV in a 10 ms run, its bag not
closed; not reproduced in about 60 runs since, cause not found. The freeze is a precaution
against the one way known to reach the parent's objects; ``faulthandler`` makes the child
print its stack if it happens again.)
"""
from __future__ import annotations

import gc
import multiprocessing
import os
import pickle
import struct
from pathlib import Path
from typing import Any, Callable, Mapping

from . import schema
from .writer import BagError, BagFolderError, BagWriteError, BagWriter, qos_yaml

_FRAME = struct.Struct('<HqI')       # topic index, log time [ns], data length
_BATCH = b'B'
_COMMAND = b'C'
_ERRORS = {'BagFolderError': BagFolderError, 'BagWriteError': BagWriteError,
           'ValueError': ValueError, 'KeyError': KeyError, 'OSError': OSError}


def _close_inherited(keep: int) -> None:
    """Close the parent's descriptors (DDS sockets, shared memory, the bag of another
    writer) in a forked child: only 0, 1, 2 and ``keep`` stay."""
    try:
        fds = [int(name) for name in os.listdir('/proc/self/fd')]
    except OSError:
        fds = list(range(3, 1024))
    for fd in fds:
        if fd > 2 and fd != keep:
            try:
                os.close(fd)
            except OSError:
                pass


def _child_main(conn: Any, path: str, kwargs: dict[str, Any],
                cpus: set[int] | None = None) -> None:
    """The child: one BagWriter, fed by batches and commands until close or EOF."""
    import faulthandler
    import signal
    # What the child inherited is frozen (the parent froze it before the fork, with the
    # collector off): collect only the child's own objects from here. A crash leaves a stack.
    gc.enable()
    try:
        faulthandler.enable(file=2)               # the process's stderr, whatever sys.stderr is
    except (OSError, ValueError):
        pass
    _close_inherited(conn.fileno())
    if cpus:                                      # off a pinned loop's CPU (vsc_run --cpu)
        try:
            os.sched_setaffinity(0, cpus)
        except (AttributeError, OSError):
            pass                                  # where it cannot be placed, it runs anywhere
    # Ctrl-C reaches the whole process group: the child must outlive it and finish the
    # batches and the close its parent still sends. It ends on 'close' or on EOF.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    def reply(*item: Any) -> None:
        try:
            conn.send_bytes(pickle.dumps(item))
        except OSError:
            pass                                  # the parent is gone

    try:
        writer = BagWriter(path, on_flush=lambda n: reply('flushed', n), **kwargs)
    except BaseException as err:                 # noqa: BLE001 - relayed to the parent
        reply('error', type(err).__name__, str(err))
        return
    reply('ok', None)
    topics: list[str] = []
    failed = False
    try:
        while True:
            try:
                packet = conn.recv_bytes()
            except (EOFError, OSError):
                break                             # the parent died: close what we have
            kind, body = packet[:1], memoryview(packet)[1:]
            if kind == _BATCH:
                if failed:
                    continue
                try:
                    pos, end = 0, len(body)
                    while pos < end:
                        index, log_time, n = _FRAME.unpack_from(body, pos)
                        pos += _FRAME.size
                        writer.write(topics[index], bytes(body[pos:pos + n]), log_time)
                        pos += n
                except BagWriteError as err:
                    failed = True
                    reply('error', 'BagWriteError', str(err))
                continue
            command, args = pickle.loads(body)
            try:
                if command == 'add_topic':
                    name, type_name, qos, extra = args
                    writer.add_topic(name, type_name, qos, **extra)
                    if name not in topics:            # added again: the same index
                        topics.append(name)
                    result = None
                elif command == 'add_metadata':
                    result = writer.add_metadata(*args)
                elif command == 'maybe_flush':
                    writer.maybe_flush()
                    continue                      # asynchronous: no reply
                elif command == 'flush':
                    result = writer.flush()
                elif command == 'close':
                    writer.close()
                    reply('ok', (writer.counts, writer.message_count,
                                 writer.flushed_message_count))
                    return
                else:
                    raise ValueError(f'unknown command {command!r}')
                reply('ok', result)
            except BaseException as err:         # noqa: BLE001 - relayed to the parent
                reply('error', type(err).__name__, str(err))
    finally:
        if not writer.closed:
            try:
                writer.close()
            except BaseException:                # noqa: BLE001 - nothing left to tell
                pass


class BagWriterProcess:
    """``BagWriter``'s interface, the writing done by a child process (module docstring)."""

    def __init__(self, path: Path | str, *, batch_bytes: int = 64 * 1024,
                 on_flush: Callable[[int], None] | None = None, start_timeout: float = 30.0,
                 cpus: set[int] | None = None, **kwargs: Any) -> None:
        """``cpus``: the CPUs the child may run on (None: those of this process); the other
        keyword arguments go to the child's :class:`~vsc_bringup.bag.writer.BagWriter`."""
        self.path = Path(path)
        self._on_flush = on_flush
        self._batch_bytes = batch_bytes
        self._buf = bytearray(_BATCH)
        self._index: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._counts: dict[str, int] = {}
        self._count = 0
        self._flushed = 0
        self._failure: str | None = None
        self._closed = False
        ctx = multiprocessing.get_context('fork')
        self._conn, child_conn = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_child_main,
                                 args=(child_conn, str(self.path), kwargs, cpus),
                                 name=f'bag writer {self.path.name}', daemon=False)
        # The child must never collect what it inherits (the parent's rclpy and DDS handles,
        # whose threads do not come along): frozen, as CPython advises for fork without exec,
        # before the fork, so that not even the child's start-up collects them.
        collecting = gc.isenabled()
        gc.disable()
        gc.freeze()
        try:
            self._proc.start()
        finally:
            gc.unfreeze()
            if collecting:
                gc.enable()
        child_conn.close()
        if not self._conn.poll(start_timeout):
            self._proc.kill()
            raise BagFolderError(f'the bag writer process for {self.path} did not start '
                                 f'within {start_timeout:.0f} s')
        self._wait()

    # ---- talking to the child ---------------------------------------------------------
    def _handle(self, item: tuple) -> tuple | None:
        """Act on one reply; return it if it answers a command."""
        if item[0] == 'flushed':
            self._flushed = item[1]
            if self._on_flush is not None:
                self._on_flush(item[1])
            return None
        if item[0] == 'error' and item[1] == 'BagWriteError' and self._failure is None:
            self._failure = item[2]         # a write failed: every later call raises
        return item

    def _drain(self) -> None:
        """Handle replies that have arrived (flush notices, a write error)."""
        while self._conn.poll():
            try:
                self._handle(pickle.loads(self._conn.recv_bytes()))
            except (EOFError, OSError):
                self._failure = self._failure or 'the bag writer process ended'
                return

    def _wait(self) -> Any:
        """The reply to the last command; its error raised as the child raised it."""
        while True:
            try:
                item = pickle.loads(self._conn.recv_bytes())
            except (EOFError, OSError):
                raise BagWriteError(f'the bag writer process for {self.path} ended '
                                    f'(exit code {self._proc.exitcode})') from None
            answer = self._handle(item)
            if answer is None:
                continue
            if answer[0] == 'ok':
                return answer[1]
            raise _ERRORS.get(answer[1], RuntimeError)(answer[2])

    def _command(self, name: str, *args: Any) -> Any:
        self._send_batch()
        self._conn.send_bytes(_COMMAND + pickle.dumps((name, args)))
        return self._wait()

    def _send_batch(self) -> None:
        if len(self._buf) > 1:
            try:
                self._conn.send_bytes(self._buf)
            except OSError as err:
                self._failure = self._failure or f'the bag writer process is gone: {err}'
            self._buf = bytearray(_BATCH)

    def _check(self) -> None:
        if self._failure is not None:
            raise BagWriteError(f'bag {self.path} failed and is incomplete: {self._failure}')
        if self._closed:
            raise BagWriteError(f'bag {self.path} is closed')

    # ---- the BagWriter interface --------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: Any = None, *,
                  definition: str | None = None, type_hash: str | None = None) -> None:
        """As ``BagWriter.add_topic``; the QoS text, the definition and the type hash are made
        here, so the child needs neither rclpy nor the message packages."""
        full = schema.normalize_type(type_name)
        if name in self._types:              # as BagWriter: once per name, the same type
            if self._types[name] != full:
                raise BagError(f'topic {name} already added with type {self._types[name]}')
            return
        self._command('add_topic', name, full, qos if isinstance(qos, str) else qos_yaml(qos),
                      {'definition': definition if definition is not None
                       else schema.message_definition(full),
                       'type_hash': type_hash if type_hash is not None
                       else schema.type_hash(full)})
        self._index[name] = len(self._index)
        self._types[name] = full
        self._counts[name] = 0

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._check()
        self._command('add_metadata', name, dict(data))

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Hand one serialized message to the child (see the module docstring)."""
        if self._failure is not None or self._closed:
            self._check()
        if log_time_ns < 0:
            raise ValueError(f'log time {log_time_ns} ns is negative')
        buf = self._buf
        buf += _FRAME.pack(self._index[topic], log_time_ns, len(data))
        buf += data
        self._counts[topic] += 1
        self._count += 1
        if len(buf) >= self._batch_bytes:
            self._send_batch()
            self._drain()

    def maybe_flush(self) -> None:
        """Send what is buffered and let the child flush on its period (timer use)."""
        if self._closed:
            return
        self._send_batch()
        try:
            self._conn.send_bytes(_COMMAND + pickle.dumps(('maybe_flush', ())))
        except OSError:
            pass
        self._drain()
        self._check()

    def flush(self) -> None:
        """Everything written so far on disk (waits for the child)."""
        self._check()
        self._command('flush')
        self._check()

    def close(self) -> None:
        if self._closed:
            return
        try:
            if self._proc.is_alive():
                counts, count, flushed = self._command('close')
                self._counts, self._count, self._flushed = dict(counts), count, flushed
            elif self._failure is None:          # died unnoticed: killed, out of memory
                self._failure = (f'the bag writer process ended early (exit code '
                                 f'{self._proc.exitcode}); what it was handed since its last '
                                 'flush is lost')
        finally:
            self._closed = True
            self._conn.close()
            self._proc.join(timeout=60)
        if self._failure is not None:
            raise BagWriteError(f'bag {self.path} failed and is incomplete: {self._failure}')

    def __enter__(self) -> 'BagWriterProcess':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def counts(self) -> dict[str, int]:
        return dict(self._counts)

    @property
    def message_count(self) -> int:
        return self._count

    @property
    def flushed_message_count(self) -> int:
        return self._flushed

    @property
    def closed(self) -> bool:
        return self._closed
