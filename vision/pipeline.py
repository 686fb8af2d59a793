"""Live evaluation (paper Fig. 9): parallel tracker workers fed through queues.

A source yields ``(t, left, right)`` items - arrays (a rendered sequence, a camera
driver) or image paths (a folder; the workers read the files, so decoding runs in
parallel too). Arrays travel through shared-memory slots, not pickles; each worker
runs its own :class:`~vision.tracker.StereoTracker` (so tracking from the previous
frame works per worker), and the results are put back in source order before they are
yielded, each with its timestamp.
"""
from __future__ import annotations

import multiprocessing as mp
import queue
import threading
import time
from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

from .calib import StereoCalibration
from .errors import VisionInputError, read_image
from .tracker import PoseRecord, StereoTracker

_STOP = None


def _worker(calib_dict, shm_name, slot_shape, n_slots, tasks, results, free, tracker_kw):
    import cv2
    cv2.setNumThreads(1)        # the workers are the parallelism; no oversubscription
    calib = StereoCalibration.from_dict(calib_dict)
    tracker = StereoTracker(calib, **tracker_kw)
    shm = shared_memory.SharedMemory(name=shm_name)
    try:
        slots = np.ndarray((n_slots,) + slot_shape, np.uint8, buffer=shm.buf)
        results.put("ready")
        while True:
            task = tasks.get()
            if task is _STOP:
                break
            idx, t, slot, left, right = task
            try:
                if slot is not None:
                    rec = tracker.track(slots[slot, 0], slots[slot, 1], t=t, frame=idx)
                else:
                    rec = tracker.track(read_image(left), read_image(right), t=t, frame=idx)
            except ValueError as exc:       # bad frame: a missing record, never a crash
                rec = PoseRecord(idx, t, False, reason=f"bad input: {exc}")
            finally:
                if slot is not None:
                    free.put(slot)
            results.put(rec)
    finally:
        del slots
        shm.close()


@dataclass
class PipelineStats:
    """Throughput of one run."""

    n_pairs: int
    n_found: int
    wall_s: float
    n_workers: int

    @property
    def pairs_per_s(self) -> float:
        return self.n_pairs / self.wall_s if self.wall_s > 0 else float("nan")

    def summary(self) -> str:
        return (f"{self.n_pairs} pairs ({self.n_found} found) in {self.wall_s:.2f} s with "
                f"{self.n_workers} workers: {self.pairs_per_s:.1f} pairs/s")


class LivePipeline:
    """Track stereo pairs with ``n_workers`` processes; yields records in source order.

    Parameters
    ----------
    calib : StereoCalibration
    n_workers : int
    slots : int, optional
        Shared-memory frame slots (bounded queue depth); default 2 per worker + 2.
    context : str
        multiprocessing start method (scripts using "spawn" need the usual
        ``if __name__ == "__main__":`` guard). "spawn" (default): clean workers; "fork" starts
        faster but can hang when the parent already ran OpenCV's thread pool or a GL
        context (seen here after rendering).
    tracker_kw : dict, optional
        Passed to each worker's StereoTracker (``use_tracking``, ``max_reprojection_px``).
    """

    def __init__(self, calib: StereoCalibration, n_workers: int = 2, *, slots: int | None = None,
                 context: str = "spawn", tracker_kw: dict | None = None):
        if not isinstance(calib, StereoCalibration):
            raise VisionInputError(f"calib: expected a StereoCalibration, found {type(calib).__name__}")
        if int(n_workers) < 1:
            raise VisionInputError(f"n_workers: expected >= 1, found {n_workers!r}")
        self.calib = calib
        self.n_workers = int(n_workers)
        self.n_slots = int(slots) if slots else 2 * self.n_workers + 2
        self.ctx = mp.get_context(context)
        self.tracker_kw = dict(tracker_kw or {})
        self.stats_: PipelineStats | None = None

    def run(self, source):
        """Process every item of ``source``; generator of :class:`PoseRecord` in order.

        Parameters
        ----------
        source : iterable of (t, left, right)
            t in s; left/right ndarray (H, W) uint8 of the calibration's size, or paths.
        """
        W, H = self.calib.image_size
        slot_shape = (2, H, W)
        shm = shared_memory.SharedMemory(create=True, size=self.n_slots * 2 * H * W)
        slots = np.ndarray((self.n_slots,) + slot_shape, np.uint8, buffer=shm.buf)
        tasks, results, free = self.ctx.Queue(), self.ctx.Queue(), self.ctx.Queue()
        for s in range(self.n_slots):
            free.put(s)
        procs = [self.ctx.Process(target=_worker, daemon=True,
                                  args=(self.calib.to_dict(), shm.name, slot_shape, self.n_slots,
                                        tasks, results, free, self.tracker_kw))
                 for _ in range(self.n_workers)]
        for p in procs:
            p.start()
        ready, t_start = 0, time.perf_counter()   # wait for the workers: the clock times tracking only
        while ready < len(procs):
            try:
                if results.get(timeout=0.5) == "ready":
                    ready += 1
            except queue.Empty:
                if any(not p.is_alive() for p in procs) or time.perf_counter() - t_start > 120:
                    for p in procs:
                        p.terminate()
                    del slots
                    shm.close()
                    shm.unlink()
                    raise RuntimeError(
                        "pipeline workers did not start (with the 'spawn' start method a script "
                        "must guard its entry point with `if __name__ == \"__main__\":`)") from None
        fed = {"n": 0, "done": False, "error": None, "stop": False}

        def feed(slots=slots):
            try:
                for idx, item in enumerate(source):
                    if fed["stop"]:
                        break
                    try:
                        t, left, right = item
                    except (TypeError, ValueError):
                        raise VisionInputError(f"source[{idx}]: expected (t, left, right), "
                                               f"found {type(item).__name__}") from None
                    if isinstance(left, np.ndarray) and isinstance(right, np.ndarray):
                        if left.shape != (H, W) or right.shape != (H, W) or left.dtype != np.uint8:
                            results.put(PoseRecord(idx, float(t), False, reason=(
                                f"bad input: expected two {W}x{H} uint8 images as in the calibration, "
                                f"found {left.shape} {left.dtype} / {right.shape}")))
                            fed["n"] = idx + 1
                            continue
                        slot = free.get()
                        if slot < 0:        # the consumer stopped early
                            break
                        slots[slot, 0] = left
                        slots[slot, 1] = right
                        tasks.put((idx, float(t), slot, None, None))
                    else:
                        tasks.put((idx, float(t), None, str(left), str(right)))
                    fed["n"] = idx + 1
            except BaseException as exc:  # reported in the main thread
                fed["error"] = exc
            finally:
                fed["done"] = True
                for _ in procs:
                    tasks.put(_STOP)

        t0 = time.perf_counter()
        th = threading.Thread(target=feed, daemon=True)
        th.start()
        pending, nxt, n_out, n_found = {}, 0, 0, 0
        try:
            while True:
                if fed["done"] and n_out >= fed["n"]:
                    break
                try:
                    rec = results.get(timeout=0.2)
                except queue.Empty:
                    if not any(p.is_alive() for p in procs) and not (fed["done"] and n_out >= fed["n"]):
                        raise RuntimeError("all pipeline workers died")
                    continue
                pending[rec.frame] = rec
                while nxt in pending:
                    r = pending.pop(nxt)
                    nxt += 1
                    n_out += 1
                    n_found += int(r.found)
                    yield r
            if fed["error"] is not None:
                raise fed["error"]
        finally:
            self.stats_ = PipelineStats(n_out, n_found, time.perf_counter() - t0, self.n_workers)
            fed["stop"] = True
            free.put(-1)                    # unblocks a feeder waiting for a free slot
            th.join(timeout=5)
            for p in procs:
                p.join(timeout=2)
                if p.is_alive():
                    p.terminate()
            del slots
            try:
                shm.close()
            except BufferError:             # a feeder thread still holds a view; freed with it
                pass
            shm.unlink()


def folder_source(left_paths, right_paths, rate_hz: float = 25.0):
    """Source of image-file pairs with timestamps k / rate_hz.

    Parameters
    ----------
    left_paths, right_paths : sequence of str
        Matched lists (same length).
    """
    L, R = list(left_paths), list(right_paths)
    if len(L) != len(R):
        raise VisionInputError(f"right images: expected as many as left ({len(L)}), found {len(R)}")
    if not L:
        raise VisionInputError("left images: expected at least one file, found none")
    return [(k / float(rate_hz), a, b) for k, (a, b) in enumerate(zip(L, R))]
