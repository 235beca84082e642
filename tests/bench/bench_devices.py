"""Device figures: DLPC350 command round trips through the simulated bridge on a pty
(programming a sequence, the per-part restart, a status read) and frame matching."""
import statistics
import time

import numpy as np

from packscan.capture.patterns import gray_phase_sequence, with_flats
from packscan.devices import dlpc350 as d
from packscan.devices.camera import Frame, FrameEvent, match_frames
from packscan.devices.projector import DLPC350Projector
from packscan.devices.sim_projector import serve_plan


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(times), max(times)


def main() -> None:
    seq = with_flats(gray_phase_sequence("u", 912, 76, 4, inverted_too=True))
    plan = d.plan_sequence(seq, 8333, 10000)
    bridge = serve_plan(plan)
    projector = DLPC350Projector.open(bridge.path)
    try:
        med, worst = timed(lambda: projector.program(plan), 5)
        print(f"projector program ({len(seq)} patterns, 17 commands + validation poll): "
              f"median {med:.2f} ms, max {worst:.2f} ms (simulated bridge on a pty)")
        med, worst = timed(projector.restart, 50)
        print(f"projector restart per part (stop + start): median {med:.2f} ms, max {worst:.2f} ms")
        med, worst = timed(projector.status, 50)
        print(f"projector status (3 reads): median {med:.2f} ms, max {worst:.2f} ms")
    finally:
        projector.close()
        bridge.close()

    rng = np.random.default_rng(0)
    image = np.zeros((1, 1), np.uint8)
    n = 40
    events = [FrameEvent(1, i, 1_000_000 + i * 10_000) for i in range(n)]
    frames = [Frame("cam0", 100 + i, 77_000_000 + e.start_us + int(rng.integers(-200, 200)), 0, image)
              for i, e in enumerate(events) if i % 13]
    med, worst = timed(lambda: match_frames(frames, events, 1000), 200)
    print(f"match_frames ({len(frames)} frames x {n} events, 3 dropped): median {med:.3f} ms, "
          f"max {worst:.3f} ms")


if __name__ == "__main__":
    main()
