"""warpsph/sweeps.py: independent runs one after another here, or side by side on a Dask
LocalCluster (two worker processes of one thread), with the same results; a failed task is one
line and the others are kept; a scheduler that does not answer is one line; SIGTERM closes the
cluster. Tiny runs on the CPU device (the isothermal shock's 94 particles to t = 2: ~1 s each)."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import dask
import numpy as np
import psutil
import pytest
from conftest import device, scene

from warpsph.simulation import Simulation
from warpsph.sweeps import Outcome, Sweep, SweepError, Task

ROOT = Path(__file__).resolve().parent.parent


def shock(sound_speed: float, device: str) -> dict:
    """The isothermal shock to t = 2 at this sound speed: the last state's arrays."""
    sim = Simulation(scene("isothermal_shock", **{"run.end_time": 2.0, "eos.sound_speed": sound_speed}),
                     device=device)
    sim.run(figure=False)
    return sim.state()


def broken(device: str) -> None:
    raise ValueError("no such particle\nsecond line")


def product(a: int, device: str, by: int) -> int:
    return a * by


def by_name(outcomes) -> dict[str, Outcome]:
    return {o.task.name: o for o in outcomes}


def test_tasks_on_a_local_cluster_give_the_results_of_a_serial_sweep():
    """Two shocks (sound speeds 1 and 1.2) in two worker processes: every array of each final state
    equal bit for bit to the same task run here; each outcome names its device."""
    tasks = [Task(f"c = {c}", shock, (c,)) for c in (1.0, 1.2)]
    here, there = Sweep(1, devices=(device(),)), Sweep(2, devices=(device(),))
    assert here.in_process(2) and not there.in_process(2)
    with here.run(tasks) as outcomes:
        serial = by_name(outcomes)
    with there.run(tasks) as outcomes:
        parallel = by_name(outcomes)
    assert sorted(parallel) == ["c = 1.0", "c = 1.2"]
    for name, outcome in parallel.items():
        assert (outcome.error, outcome.device, outcome.at_once) == (None, device(), 2)
        assert serial[name].at_once == 1
        a, b = serial[name].value, outcome.value
        assert sorted(a) == sorted(b)
        for key in a:
            assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), key
    # the two tasks differ: the comparison above could have failed
    assert not np.array_equal(serial["c = 1.0"].value["position"], serial["c = 1.2"].value["position"])


def test_task_k_takes_device_k_mod_the_list():
    tasks = [Task(str(k), lambda device: device) for k in range(5)]
    with Sweep(1, devices=("cpu", "cuda:0")).run(tasks) as outcomes:
        assert [o.value for o in outcomes] == ["cpu", "cuda:0", "cpu", "cuda:0", "cpu"]


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failed_task_is_one_line_and_the_others_are_kept(tmp_path, jobs):
    """Here and on two workers: the failed task's line names it, its device and its error (first
    line); on a worker its log holds the traceback; the other task's result comes back."""
    log = tmp_path / "broken.log" if jobs > 1 else None
    tasks = [Task("the broken task", broken, log=log), Task("the good task", product, (6,), {"by": 7})]
    with Sweep(jobs, devices=("cpu",)).run(tasks) as outcomes:
        done = by_name(outcomes)
    assert done["the good task"].value == 42 and done["the good task"].error is None
    where = f" (its output: {log})" if log else ""
    assert done["the broken task"].error == f"the broken task failed on cpu: ValueError: no such particle{where}"
    if log:
        assert "Traceback" in log.read_text() and "no such particle" in log.read_text()


def test_a_scheduler_that_does_not_answer_is_one_line():
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(SweepError) as error:
            with Sweep(scheduler="tcp://127.0.0.1:1").run([Task("t", lambda device: 0)]):
                pass
    assert str(error.value) == ("--scheduler tcp://127.0.0.1:1: Timed out trying to connect to tcp://127.0.0.1:1 "
                                "after 1 s; allowed: the address of a running Dask scheduler (tcp://host:8786)")


def test_sigterm_closes_the_local_cluster(tmp_path):
    """A sweep of two long tasks stopped by SIGTERM once both run: the process leaves through the
    cluster's close (exit status 143, not death by the signal) and no worker process is left."""
    script = textwrap.dedent(f"""
        import time
        from pathlib import Path
        from warpsph.sweeps import Sweep, Task

        def wait(name, device):
            Path({str(tmp_path)!r}, name).touch()
            time.sleep(120)

        with Sweep(2).run([Task(n, wait, (n,)) for n in ("a", "b")]) as outcomes:
            list(outcomes)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        start = time.monotonic()
        while not ((tmp_path / "a").exists() and (tmp_path / "b").exists()):
            assert proc.poll() is None and time.monotonic() - start < 120
            time.sleep(0.2)
        workers = psutil.Process(proc.pid).children(recursive=True)
        assert len(workers) >= 2
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 143
        gone, alive = psutil.wait_procs(workers, timeout=10)
        assert alive == []
    finally:
        if proc.poll() is None:
            proc.kill()
