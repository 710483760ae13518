#!/usr/bin/env python3
"""The real-time rod against MuJoCo 4.0.1's flex rod in the same minutes.

This VM's speed drifts by up to 2x over an hour, so a step time measured
in another hour is no baseline. This alternates, ROUNDS times, 20 runs of
MuJoCo's stiff-edge flex rod at dt = 0.05 s in this process (as
`mujoco_rod.py` builds it) with `tube-bench cable` (20 runs in its own
process) at Nelt 4 and 5, and prints each side's median and the ratio.

    python3 -m venv /tmp/mj && /tmp/mj/bin/pip install mujoco==4.0.1 numpy
    cargo build --release -p tube_bench
    /tmp/mj/bin/python crates/tube_bench/baselines/cable_vs_mujoco.py [ROUNDS]
"""
import json
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mujoco_rod  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..")
BENCH = os.path.join(ROOT, "target", "release", "tube-bench")


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    xml = mujoco_rod.flex_rod(0.05, "0.0002 1", 0.0)
    print("| round | MuJoCo 4.0.1 (µs a step) | Nelt | tube (µs a step) | ratio | tube trajectory error |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in range(rounds):
        mj = statistics.median(mujoco_rod.run(xml, 0.05, 20.0)[0] for _ in range(20))
        for n in [4, 5]:
            out = subprocess.run([BENCH, "cable", "--elements", str(n), "--dt", "0.05"],
                                 capture_output=True, text=True, check=True).stdout
            ours = json.loads(out)
            print(f"| {r + 1} | {mj:.1f} | {n} | {ours['median_us']:.1f} | {mj / ours['median_us']:.1f} | "
                  f"{ours['trajectory_error']:.3f} |")


if __name__ == "__main__":
    main()
