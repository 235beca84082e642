"""The measurement pool: measurement off the event loop, in processes or threads.

Processes are started with ``spawn`` (never ``fork``: the daemon has threads for the
serial links and Modbus, and a forked copy of their locks can deadlock), single-threaded
in their numerical libraries (one core per worker), and warmed up at start, so the
first part does not pay for importing the measurement. A worker that
dies or hangs is replaced with its whole pool; the part it was measuring gets VERDICT 4
and the next part is measured by the new pool.
"""
from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..plc.faults import FaultCode
from .cycle import CycleFault

log = logging.getLogger("packscan.station.workers")


def _warm_up() -> int:
    import packscan.measure  # noqa: F401  (imports numpy, scipy, cv2 once per worker)

    return os.getpid()


def measure_in_worker(capture, options, preview: bool = False) -> tuple[str, Any]:
    """Runs in a worker: ``("ok", measurement dict)`` or ``("not_found" | "error",
    one-line message)``. Never raises, so a worker's exception types need not pickle.
    With ``preview`` the dict also has ``preview`` (:func:`~.preview.part_preview`)."""
    try:
        from ..errors import PackscanError
        from ..measure import measure_capture
        from .preview import part_preview

        try:
            measurement = measure_capture(capture, options)
            out = measurement.to_json()
            if preview:
                out["preview"] = part_preview(measurement.points, out["box"])
            return "ok", out
        except PackscanError as err:
            return ("not_found" if _is_not_found(err) else "error"), str(err)
    except Exception as err:  # noqa: BLE001 - reported as one line, never a traceback
        return "error", f"{type(err).__name__}: {err}"


def _is_not_found(err: Exception) -> bool:
    from .. import measure

    cls = getattr(measure, "NoObjectError", None)
    return (cls is not None and isinstance(err, cls)) or "no object" in str(err).lower()


class MeasurementPool:
    """``await pool.measure(capture)`` → the measurement dict, or :class:`CycleFault`
    with reasons ("object_not_found",) or ("device_fault",)."""

    def __init__(self, kind: str = "process", workers: int = 2, options: Any = None,
                 timeout: float = 10.0, preview: bool = False):
        self.kind, self.workers, self.options, self.timeout = kind, workers, options, timeout
        self.preview = preview  # the web interface's picture data (:mod:`.preview`) too
        if kind == "process":  # one core per worker: no BLAS/OpenMP thread pools competing
            for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
                os.environ.setdefault(name, "1")
        self._executor: Executor | None = None

    def _make(self) -> Executor:
        if self.kind == "thread":
            return ThreadPoolExecutor(self.workers, thread_name_prefix="measure")
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))

    async def start(self) -> None:
        self._executor = self._make()
        if self.kind == "process":
            loop = asyncio.get_running_loop()
            jobs = [loop.run_in_executor(self._executor, _warm_up) for _ in range(self.workers)]
            pids = await asyncio.gather(*jobs)
            log.info("measurement pool: %d processes (%s)", len(set(pids)),
                     ", ".join(str(p) for p in sorted(set(pids))))

    async def measure(self, capture) -> dict:
        if self._executor is None:
            raise CycleFault("measurement pool not started")
        loop = asyncio.get_running_loop()
        try:
            job = loop.run_in_executor(self._executor, measure_in_worker, capture, self.options,
                                       self.preview)
            status, value = await asyncio.wait_for(job, self.timeout)
        except asyncio.TimeoutError:
            self.restart(f"a measurement took longer than {self.timeout:g} s")
            raise CycleFault(f"measurement took longer than {self.timeout:g} s",
                             fault_code=FaultCode.MEASUREMENT_TIMEOUT) from None
        except BrokenProcessPool:
            self.restart("a measurement process died")
            raise CycleFault("measurement process died",
                             fault_code=FaultCode.INTERNAL_ERROR) from None
        except asyncio.CancelledError:
            raise
        if status == "ok":
            return value
        if status == "not_found":
            raise CycleFault(f"measurement: {value}", ("object_not_found",))
        raise CycleFault(f"measurement: {value}", ("device_fault",))

    def restart(self, why: str) -> None:
        """Replace the pool (after a worker died or hung), killing its processes."""
        log.error("measurement pool restarted: %s", why)
        old, self._executor = self._executor, self._make()
        if old is not None:
            self._kill(old)

    @staticmethod
    def _kill(executor: Executor) -> None:
        processes = getattr(executor, "_processes", None) or {}
        for process in list(processes.values()):
            try:
                process.terminate()
            except Exception:  # noqa: BLE001
                pass
        executor.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        if self._executor is not None:
            if self.kind == "process":
                self._kill(self._executor)
            else:
                self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None
