"""A real Dask cluster on 127.0.0.1, every process from the wheel's venv in a folder without the
checkout (issue 7, item 2): `dask scheduler`, two `dask worker` processes, `linkedftc sweep
--scheduler`.  runs.csv equals the local pool's; losing one worker mid-sweep is survived;
losing every worker, or the scheduler, ends the sweep with one line naming the resume
command, and resuming completes it with nothing lost.

Slow tier.  Every process runs in its own session and is killed at teardown; every wait is
bounded.  Each worker has its own empty loop cache, as a separate machine would: the
compiled loop reaches it through the scheduler.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest
from sweep_rows import comparable
from wheel_env import installed_wheel

pytestmark = pytest.mark.slow

START_TIMEOUT = 60  # s for a scheduler or a worker to come up
SWEEP_TIMEOUT = 300  # s for a whole sweep
LOSS_TIMEOUT = 240  # s for a sweep to notice that its cluster is gone
#: 24 runs of the full paper scenario (~0.3 s each once compiled): long enough to kill a worker
#: while runs are in flight.
SPEC = """
base = "paper"
description = "test: the cluster sweep"
[grid]
"gains.k1" = [1.0, 2.0]
[monte_carlo]
seeds = 12
seed_start = 1
[analysis]
success_time = 5.0
"""
N_RUNS = 24


@pytest.fixture(scope="module")
def we(tmp_path_factory):
    return installed_wheel(tmp_path_factory.getbasetemp() / "wheel-env")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A scheduler and N workers, each a `dask` process of the venv in its own empty folder."""

    def __init__(self, we, name: str, n_workers: int):
        self.we, self.port = we, free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.folder = we.empty_folder(f"cluster-{name}")
        self.procs: list[subprocess.Popen] = []
        self.scheduler = self._start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                                   "--no-dashboard"])
        self.workers = [self.start_worker(i) for i in range(n_workers)]
        self.wait_for_workers(n_workers)

    def _start(self, name: str, args: list[str], **env: str) -> subprocess.Popen:
        cwd = self.folder / name
        cwd.mkdir()
        with open(cwd / "log.txt", "w") as log:
            proc = subprocess.Popen([str(self.we.bin / "dask"), *args], cwd=cwd, env=self.we.env(**env),
                                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append(proc)
        return proc

    def start_worker(self, i: int) -> subprocess.Popen:
        cache = self.folder / f"worker-{i}-cache"
        return self._start(f"worker-{i}-{len(self.procs)}", [
            "worker", self.address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--death-timeout", "60",
            "--name", f"w{i}-{len(self.procs)}"], LINKEDFTC_CACHE=str(cache))

    def wait_for_workers(self, n: int) -> None:
        """Poll the scheduler (one client process, bounded) until ``n`` workers have joined."""
        code = (f"import time; from distributed import Client; c = Client({self.address!r}, timeout='30s'); "
                f"t = time.monotonic() + {START_TIMEOUT}\n"
                f"while len(c.scheduler_info()['workers']) != {n} and time.monotonic() < t: time.sleep(0.2)\n"
                "print(len(c.scheduler_info()['workers'])); c.close()")
        res = self.we.python(code, cwd=self.folder, timeout=START_TIMEOUT + 60)
        if res.returncode != 0 or res.stdout.strip() != str(n):
            logs = "\n".join((p / "log.txt").read_text()[-1500:] for p in self.folder.iterdir() if p.is_dir())
            pytest.fail(f"cluster did not reach {n} workers ({res.stdout.strip()}{res.stderr[-500:]}):\n{logs}")

    @staticmethod
    def kill(proc: subprocess.Popen) -> None:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)

    def close(self) -> None:
        for proc in reversed(self.procs):
            try:
                self.kill(proc)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass


@pytest.fixture
def cluster(request, we):
    made = []

    def make(name: str, n_workers: int = 2) -> Cluster:
        made.append(Cluster(we, name, n_workers))
        return made[-1]

    yield make
    for c in made:
        c.close()


def spec_in(folder: Path) -> Path:
    path = folder / "cluster.toml"
    path.write_text(SPEC)
    return path


def rows_of(folder: Path) -> dict[str, dict]:
    """runs.csv by run id, without the timing columns."""
    return {r["run_id"]: r for r in comparable(folder)}


def data_lines(path: Path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def start_sweep(we, here: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(we.bin / "linkedftc"), "sweep", str(spec_in(here)), "--out", "s", "--no-plots",
                             "--quiet", *args], cwd=here, env=we.env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float) -> subprocess.CompletedProcess:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=30)
        pytest.fail(f"the sweep did not end within {timeout} s:\n{err[-3000:]}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def wait_for_rows(path: Path, n: int, proc: subprocess.Popen, timeout: float = SWEEP_TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while data_lines(path) < n:
        assert proc.poll() is None, f"the sweep ended before {n} rows: {proc.communicate()[1][-3000:]}"
        assert time.monotonic() < deadline, f"no {n} rows in {timeout} s"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def local(we):
    """The reference: the same sweep on the local pool of the wheel's venv."""
    here = we.empty_folder("cluster-local")
    res = finish(start_sweep(we, here, "--workers", "2"), SWEEP_TIMEOUT)
    assert res.returncode == 0, res.stderr[-3000:]
    rows = rows_of(here / "s")
    assert len(rows) == N_RUNS and {r["status_text"] for r in rows.values()} == {"ok"}
    return rows


# ------------------------------------------------------------------------------------- tests
def test_cluster_sweep_equals_local_pool(we, cluster, local):
    c = cluster("equal")
    here = we.empty_folder("cluster-equal-client")
    res = finish(start_sweep(we, here, "--scheduler", c.address), SWEEP_TIMEOUT)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    assert rows_of(here / "s") == local
    assert f"dask {c.address}" in (here / "s" / "sweep.json").read_text()
    # both workers ran, each from an empty cache: the compiled loop reached them through the scheduler
    assert all(list((c.folder / f"worker-{i}-cache").glob("*")) for i in range(2))


def test_losing_one_worker_is_survived(we, cluster, local):
    c = cluster("lose-one")
    here = we.empty_folder("cluster-lose-one-client")
    proc = start_sweep(we, here, "--scheduler", c.address)
    wait_for_rows(here / "s" / "runs.csv", 2, proc)
    c.kill(c.workers[0])
    res = finish(proc, SWEEP_TIMEOUT)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    assert rows_of(here / "s") == local, "every run done once, with the local pool's numbers"


def _assert_ended_with_resume_line(res: subprocess.CompletedProcess, folder: Path) -> None:
    assert res.returncode not in (0, None), res.stderr[-3000:]
    assert "Traceback" not in res.stderr + res.stdout, res.stderr[-3000:]
    lines = res.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("linkedftc sweep: "), res.stderr[-3000:]
    assert "--resume" in lines[-1] and str(folder.name) in lines[-1], lines[-1]


def _resume_locally_and_compare(we, here: Path, rows_before: dict, local: dict) -> None:
    res = subprocess.run([str(we.bin / "linkedftc"), "sweep", "--resume", "s", "--workers", "2", "--no-plots",
                          "--quiet"], cwd=here, env=we.env(), capture_output=True, text=True, timeout=SWEEP_TIMEOUT)
    assert res.returncode == 0, res.stderr[-3000:]
    after = rows_of(here / "s")
    assert after == local, "resumed: every run once, the local pool's numbers"
    assert all(after[k] == v for k, v in rows_before.items()), "nothing written before the loss was lost"


@pytest.mark.parametrize("lose", ["all-workers", "scheduler"])
def test_losing_the_cluster_ends_with_the_resume_command(we, cluster, local, lose):
    c = cluster(lose)
    here = we.empty_folder(f"cluster-{lose}-client")
    proc = start_sweep(we, here, "--scheduler", c.address)
    wait_for_rows(here / "s" / "runs.csv", 2, proc)
    for p in c.workers if lose == "all-workers" else [c.scheduler]:
        c.kill(p)
    res = finish(proc, LOSS_TIMEOUT)
    _assert_ended_with_resume_line(res, here / "s")
    before = {k: v for k, v in rows_of(here / "s").items() if v["status_text"] == "ok"}
    assert len(before) >= 2
    _resume_locally_and_compare(we, here, before, local)
