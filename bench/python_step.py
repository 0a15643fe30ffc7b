"""Times one Controller step from Python (issue 2 acceptance: < 10 us at 370 muscles).

Fixed seed, inputs rotating through 64 frames, warm-up, 7 repetitions, median
and min. Also times the batch call and the NumPy reference in the same run.
Usage: python bench/python_step.py [n_muscles]
"""

import platform
import sys
import time

import numpy as np

import ephc
from ephc import reference as ref


def frames(n, count=64, seed=42):
    rng = np.random.default_rng(seed)
    l_opt = 0.05 + 0.2 * rng.uniform(size=n)
    phase, omega = 2 * np.pi * rng.uniform(size=n), 2 * np.pi * (0.5 + 2 * rng.uniform(size=n))
    t = 0.5 * np.arange(count) / count
    lengths = l_opt * (1 + 0.2 * np.sin(np.outer(t, omega) + phase))
    velocities = l_opt * 0.2 * omega * np.cos(np.outer(t, omega) + phase)
    return l_opt, lengths, velocities


def make(cls, l_opt):
    ctrl = cls(l_opt, 1e-4, ephc.Mat156(1e6, 5.0))
    ctrl.set_open_loop(0.05)
    return ctrl


def per_call(fn, calls, repeats=7):
    fn(max(calls // 10, 1))  # warm-up
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn(calls)
        samples.append((time.perf_counter() - start) / calls)
    return np.median(samples), min(samples)


def main(n=370):
    l_opt, lengths, velocities = frames(n)
    clock = [0.0]

    # Inputs prepared outside the timed loop: a list of 64 (n,) arrays each.
    length_rows = [np.ascontiguousarray(row) for row in lengths]
    velocity_rows = [np.ascontiguousarray(row) for row in velocities]

    def stepper(ctrl, out=None):
        def run(calls):
            t = clock[0]
            step = ctrl.step
            if out is None:
                for k in range(calls):
                    t += 1e-4
                    step(t, length_rows[k & 63], velocity_rows[k & 63])
            else:
                for k in range(calls):
                    t += 1e-4
                    step(t, length_rows[k & 63], velocity_rows[k & 63], out)
            clock[0] = t
        return run

    core = make(ephc.Controller, l_opt)
    core.step(0.0, lengths[0], velocities[0])
    rows = []
    rows.append(("ephc step()", *per_call(stepper(core), 20000)))
    rows.append(("ephc step(out=)", *per_call(stepper(core, ephc.StepResult(n)), 20000)))
    batch_steps = 2000
    tiled_l = np.tile(lengths, (batch_steps // 64 + 1, 1))[:batch_steps]
    tiled_v = np.tile(velocities, (batch_steps // 64 + 1, 1))[:batch_steps]

    def batch(calls):
        for _ in range(calls):
            times = clock[0] + 1e-4 * np.arange(1, batch_steps + 1)
            clock[0] = times[-1]
            core.run(times, tiled_l, tiled_v)
    median, best = per_call(batch, 3)
    rows.append(("ephc run() per step", median / batch_steps, best / batch_steps))
    oracle = make(ref.Controller, l_opt)
    oracle.step(0.0, lengths[0], velocities[0])
    rows.append(("reference step()", *per_call(stepper(oracle), 300, repeats=3)))
    print(f"# {n} muscles; {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, ephc {ephc.__version__}")
    print(f"| call | median us | min us | ns per muscle-step (median) | vs reference |")
    print("|---|---|---|---|---|")
    ref_median = rows[-1][1]
    for name, median, best in rows:
        print(f"| {name} | {median * 1e6:.2f} | {best * 1e6:.2f} | {median / n * 1e9:.1f} | {ref_median / median:.0f}x |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 370)
