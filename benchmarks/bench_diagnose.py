"""Speed of `linkedftc diagnose`: the 500-s paper log at 1 kHz (500,000 samples) through the
offline monitor, beside the closed loop of `simulate paper` that made it, in one run.

    python benchmarks/bench_diagnose.py [--repeat 3] [--bag-rate 0.01]      (part of `make bench`)

Times (best of --repeat): the loop of `simulate paper --monitor memory` (its ``loop_time``, the
C loop alone), the offline monitor on that run's measured signals and commands (the compiled
step over every sample, warm cache), the whole diagnosis of the run folder (reading
trajectory.npz, the noise drawn again, the monitor, the windows), and the writing (rosbags) and
reading (logs/mcap_scan.py, then the decoding of the messages) of a bag of the same run logged at
--bag-rate.
Target: the monitor in at most the loop's time.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import linkedftc
from linkedftc.logs.bag_reader import read_bag
from linkedftc.logs.bag_writer import export_bag
from linkedftc.logs.diagnosis import diagnose
from linkedftc.logs.reading import read_recording


def best(f, repeat: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bag-rate", type=float, default=0.01, help="logging interval of the bag read [s]")
    args = ap.parse_args()
    sc = linkedftc.load_scenario("paper").with_overrides(
        {"monitor.name": "memory", "logging.commanded": True, "logging.interval": 0.001})
    linkedftc.simulate(sc, progress=False)  # warm: compile or load the loop
    loops = []
    for _ in range(args.repeat):
        res = linkedftc.simulate(sc, progress=False)
        loops.append(res.loop_time)
    loop = min(loops)
    bank = [b.label for b in sc.bank]
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        res.save(run, plots=False)
        rec = read_recording(run, sc.model, bank)
        diagnose(rec, sc)  # warm: compile or load the offline monitor
        monitor = min(diagnose(rec, sc).monitor_time for _ in range(args.repeat))
        whole, d = best(lambda: diagnose(read_recording(run, sc.model, bank), sc), args.repeat)
        small = linkedftc.load_scenario("paper").with_overrides(
            {"monitor.name": "memory", "logging.commanded": True, "logging.interval": args.bag_rate})
        linkedftc.simulate(small, progress=False).save(Path(tmp) / "small", plots=False)
        t0 = time.perf_counter()
        bag = export_bag(Path(tmp) / "small", Path(tmp) / "small.bag")
        write = time.perf_counter() - t0
        read, brec = best(lambda: read_bag(bag, sc.model), 1)
    ok = d.summary()["all_identified"]
    print(f"{'diagnose, paper 500 s at 1 kHz (500,000 samples)':<62} {'time [s]':>9} {'vs loop':>8} {'target':>8}")
    print(f"{'simulate paper --monitor memory: the C loop':<62} {loop:9.3f} {1.0:8.2f}")
    print(f"{'offline monitor (compiled), every sample':<62} {monitor:9.3f} {monitor / loop:8.2f} {'<= 1':>8}")
    print(f"{'whole diagnosis of the run folder (read, noise, monitor)':<62} {whole:9.3f} {whole / loop:8.2f}")
    n = brec.n
    print(f"{f'bag at {args.bag_rate:g} s ({n} samples, 7 topics): write':<62} {write:9.3f}")
    print(f"{f'bag at {args.bag_rate:g} s: read 4 topics (MCAP walk), decode, align':<62} {read:9.3f}")
    print(f"all five failures identified: {ok}; {d.run.backend}; "
          f"{rec.n / monitor / 1e6:.2f} M samples/s offline, {res.steps / loop / 1e6:.2f} M steps/s in the loop")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
