"""Trial throughput of ephc.study with 1 and 2 Dask worker processes, and the machinery's overhead per trial.

    python scripts/study_benchmark.py                 # ~2-4 min on 2 idle cores (extra `study` installed)
    python scripts/study_benchmark.py --trials 40 --json out.json

The scenario is an elbow flexion of ``--duration`` s (default 3 s: ~0.3 s a run); every
trial varies kp in [2, 6] (a "sobol" design: the same parameters in every measurement). One run measures,
in this order and on the same machine state:

1. a study with a LocalCluster of 1 worker process (after its warm-up, which builds the model in the
   worker): the trial throughput between the first and the last result that came back (trials/s), so the
   cluster's start-up and the first build are not counted;
2. the simulation alone: ``elbow_flexion`` for the same parameters, one after the other, in each of
   ``--processes`` fresh Python processes (after one warm-up run), the median time per trial; the median
   over the processes (a worker is a fresh process too, and a process's speed varies by a few % with its
   memory layout);
3. the same study with a LocalCluster of 2 worker processes.

Reported: throughput(2) / throughput(1) (docs/study.md asks >= 1.6 on 2 cores) and the overhead per trial
of the study machinery, 1 / (throughput(1) x simulation time) - 1 (<= 5 %), and the part of it outside the
run itself, 1 / (throughput(1) x the run's median time in the worker) - 1. Machine load
(os.getloadavg) is printed beside the numbers: on a shared machine both ratios fall with the other
processes' load.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

_SIMULATION_ALONE = """
import json, statistics, sys, time
from ephc.validation.scenarios import elbow_flexion
fixed, params = json.loads(sys.argv[1]), json.loads(sys.argv[2])
elbow_flexion(**fixed, kp=params[0]["kp"])  # builds and caches the model in this process
times = []
for p in params:
    began = time.perf_counter()
    elbow_flexion(**fixed, **p)
    times.append(time.perf_counter() - began)
print(statistics.median(times))
"""


def _simulation_time(params, fixed):
    """The median time of the trials' simulations run one after the other in a fresh Python process, as a
    worker process is (a process's own speed varies by a few % with its memory layout; this one, which
    ran clients, is not the reference)."""
    done = subprocess.run(
        [sys.executable, "-c", _SIMULATION_ALONE, json.dumps(fixed), json.dumps(params)],
        check=True,
        capture_output=True,
        text=True,
    )
    return float(done.stdout.split()[-1])


def _throughput(folder, workers, trials, fixed):
    from ephc.study import Study

    stamps = []
    study = Study(
        os.path.join(folder, f"workers_{workers}.study"),
        scenario="elbow-flexion",
        params={"kp": (2.0, 6.0)},
        fixed=fixed,
        sampler="sobol",
        seed=0,
    )
    study.run(trials, workers=workers, progress=lambda done, total, best: stamps.append((time.perf_counter(), done)))
    (t0, n0), (t1, n1) = stamps[0], stamps[-1]
    params = [dict(t.params) for t in sorted(study.trials, key=lambda t: t.number)]
    durations = [t.user_attrs["duration"] for t in study.trials]
    return (n1 - n0) / (t1 - t0), params, statistics.median(durations)


def measure(trials, duration, processes):
    """One measurement (the three steps above) -> a dict of its numbers."""
    fixed = {"duration": duration, "switch_time": 0.2}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        one, params, worker_one = _throughput(folder, 1, trials, fixed)
        alone = [_simulation_time(params, fixed) for _ in range(processes)]
        two, _, worker_two = _throughput(folder, 2, trials, fixed)
    simulation = statistics.median(alone)
    return {
        "trials": trials,
        "simulation_s": simulation,
        "simulation_s_per_process": alone,
        "in_worker_s": {"1": worker_one, "2": worker_two},
        "throughput_per_s": {"1": one, "2": two},
        "ratio_2_over_1": two / one,
        "overhead_per_trial": 1.0 / (one * simulation) - 1.0,
        "overhead_vs_worker_run": 1.0 / (one * worker_one) - 1.0,
        "load_before": load_before,
        "load_after": os.getloadavg(),
    }


def _print(report):
    alone = report["simulation_s_per_process"]
    spread = ", ".join(f"{t * 1e3:.0f}" for t in alone)
    one, two = report["throughput_per_s"]["1"], report["throughput_per_s"]["2"]
    worker = report["in_worker_s"]
    print(
        f"simulation alone      {report['simulation_s'] * 1e3:.0f} ms a trial "
        f"(median of {len(alone)} fresh processes: {spread})"
    )
    print(f"in the worker         {worker['1'] * 1e3:.0f} ms (1 worker), {worker['2'] * 1e3:.0f} ms (2 workers)")
    print(f"throughput 1 worker   {one:.2f} trials/s")
    print(f"throughput 2 workers  {two:.2f} trials/s: ratio {two / one:.2f} (>= 1.6 asked)")
    print(f"overhead per trial    {100 * report['overhead_per_trial']:.1f} % of the simulation (<= 5 % asked)")
    print(
        f"  of it outside the run {100 * report['overhead_vs_worker_run']:.1f} % "
        "(1 / (throughput x the run's time in the worker) - 1)"
    )
    print(
        f"load average          {report['load_before'][0]:.1f} before, {report['load_after'][0]:.1f} after "
        f"({os.cpu_count()} CPUs)"
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30, help="trials per measurement (default 30)")
    parser.add_argument(
        "--duration", type=float, default=3.0, help="simulated time of each run [s] (default 3: ~0.3 s a run)"
    )
    parser.add_argument(
        "--processes", type=int, default=3, help="fresh processes timing the simulation alone (default 3)"
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="measurements, each reported, then the medians (default 1)"
    )
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args(argv)
    reports = []
    for k in range(args.repeat):
        if args.repeat > 1:
            print(f"measurement {k + 1} of {args.repeat}", flush=True)
        reports.append(measure(args.trials, args.duration, args.processes))
        _print(reports[-1])
    summary = {"cpus": os.cpu_count(), "measurements": reports}
    if args.repeat > 1:
        keys = ("ratio_2_over_1", "overhead_per_trial", "overhead_vs_worker_run")
        summary["median"] = {key: statistics.median(r[key] for r in reports) for key in keys}
        summary["range"] = {key: (min(r[key] for r in reports), max(r[key] for r in reports)) for key in keys}
        m, r = summary["median"], summary["range"]
        print(
            f"median of {args.repeat}: ratio {m['ratio_2_over_1']:.2f} ({r['ratio_2_over_1'][0]:.2f}-"
            f"{r['ratio_2_over_1'][1]:.2f}), overhead {100 * m['overhead_per_trial']:.1f} % "
            f"({100 * r['overhead_per_trial'][0]:.1f} to {100 * r['overhead_per_trial'][1]:.1f}), outside the run "
            f"{100 * m['overhead_vs_worker_run']:.1f} % ({100 * r['overhead_vs_worker_run'][0]:.1f} to "
            f"{100 * r['overhead_vs_worker_run'][1]:.1f})"
        )
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(summary, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
