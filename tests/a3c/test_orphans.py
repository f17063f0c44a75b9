"""Worker processes die with the main process: after ``kill -9`` of ``loat-train``, no worker
keeps training (issue 11: both A3C workers used to be re-parented to init and ran on)."""

import signal
import subprocess
import sys
import time

import psutil
import pytest

#: The algorithm's settings, and how many worker processes its main process starts.
CASES = {
    "a3c": (["algo=a3c"], 2),  # the local backend: two forked A3C workers
    "a2c": (["algo=a2c", "algo.envs_per_worker=16"], 1),  # rank 0 is the main process
}


def _alive(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(CASES))
def test_no_worker_survives_a_sigkill_of_the_main_process(algo, tmp_path):
    settings, n_workers = CASES[algo]
    args = [
        sys.executable,
        "-m",
        "loat_graph.cli.train",
        "experiment=hoz",
        "debug=tiny",
        *settings,
        "algo.total_decisions=100000000",
        "algo.workers=2",
        f"out_dir={tmp_path / 'run'}",
        "suite=small",
        "val_suites=[small]",
        "val_episodes=8",
        "progress=false",
    ]
    with open(tmp_path / "log.txt", "wb") as log:
        main = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    workers: list[psutil.Process] = []
    try:
        deadline = time.time() + 300
        while time.time() < deadline and main.poll() is None:
            workers = [p for p in psutil.Process(main.pid).children(recursive=True) if _alive(p)]
            if len(workers) >= n_workers:
                break
            time.sleep(0.5)
        assert len(workers) >= n_workers, (tmp_path / "log.txt").read_text()[-3000:]
        time.sleep(3)  # let them train
        assert all(_alive(p) for p in workers)
        main.send_signal(signal.SIGKILL)
        main.wait(timeout=30)
        time.sleep(10)
        survivors = [p.pid for p in workers if _alive(p)]
        assert survivors == [], f"workers {survivors} outlived the killed main process"
    finally:
        if main.poll() is None:
            main.kill()
            main.wait()
        for p in workers:
            if _alive(p):
                p.kill()
