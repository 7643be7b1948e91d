"""``batch --scheduler``: the batch on a real local Dask cluster (a scheduler and two worker
processes on 127.0.0.1, started here with the venv's ``dask`` command), and the manifest
behind ``--skip-done`` and ``--json`` (docs/farm.md).

Every run is the real launcher in a subprocess; every .blend is checked afterwards with
``blend_state``: it opens, and holds its old bytes or exactly one save (its ``.blend1`` is
the file from before the batch, which a second save would have rotated away).
"""

from __future__ import annotations

import fcntl
import importlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest
from distributed import Client

from launcher import appended_object, blend_state, launcher_command, leftovers, make_scene

EXIT_FAILED, EXIT_NO_FILE, EXIT_SCHEDULER = 1, 3, 6
DASK = Path(sys.executable).parent / "dask"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Cluster:
    """``dask scheduler`` and two ``dask worker`` processes (one thread each, under a nanny
    that restarts a killed worker), and a client to watch them."""

    def __init__(self, folder: Path):
        self.address = f"tcp://127.0.0.1:{_free_port()}"
        port = self.address.rsplit(":", 1)[1]
        self.logs = folder
        self.processes = [self._start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", port,
                                      "--no-dashboard")]
        self.client = Client(self.address, timeout=30)
        self.processes += [self._start(f"worker{i}", "worker", self.address, "--nthreads", "1", "--host", "127.0.0.1",
                                       "--no-dashboard", "--name", f"w{i}") for i in range(2)]
        self.client.wait_for_workers(2, timeout=60)

    def _start(self, log: str, *args: str) -> subprocess.Popen:
        stream = open(self.logs / f"{log}.log", "w")  # noqa: SIM115 (closed with the process)
        return subprocess.Popen([str(DASK), *args], stdout=stream, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, process_group=0)

    def worker_pids(self) -> dict[str, int]:
        """The pid of each worker process (the one that runs the tasks), by address."""
        return self.client.run(os.getpid)

    def close(self) -> None:
        self.client.close()
        for process in reversed(self.processes):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    started = Cluster(tmp_path_factory.mktemp("dask"))
    yield started
    started.close()


def _library(folder: Path, count: int) -> dict[str, bytes]:
    """``count`` scenes and one file that is no .blend; each file's bytes."""
    first = make_scene(folder / "a.blend")
    for index in range(1, count):
        (folder / f"{'abcdefgh'[index]}.blend").write_bytes(first.read_bytes())
    (folder / "broken.blend").write_bytes(b"not a blend file")
    return {path.name: path.read_bytes() for path in sorted(folder.glob("*.blend"))}


def _summary(stdout: str) -> dict[str, list[str]]:
    """The summary table's rows by file name."""
    lines = stdout.split("\nSummary: ", 1)[1].splitlines()[2:]
    return {line.split()[0]: line.split() for line in lines if line.startswith("  ")}


def _children_running(pid: int) -> list[psutil.Process]:
    try:
        return [p for p in psutil.Process(pid).children(recursive=True) if "shading-models" in " ".join(p.cmdline())]
    except psutil.Error:
        return []


def test_a_library_on_the_cluster_survives_a_broken_file_and_a_killed_worker(cluster, extension, tmp_path):
    """Issue 11: one task per file; the broken file is named and fails alone; the worker killed
    while it bakes has its file retried on a worker, which saves it once; each file is
    printed as it finishes; the summary and exit code are the local batch's."""
    before = _library(tmp_path, 4)
    names = sorted(before)
    command, env = launcher_command(extension, ["batch", "--scheduler", cluster.address, "bake", "--model", "flat",
                                                "--name", "Farm", "--save", *names])
    batch = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    # Kill the first worker seen running a file's Blender, while it runs.
    killed, orphan = None, None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline and batch.poll() is None:
        for pid in cluster.worker_pids().values():
            children = _children_running(pid)
            if children:
                orphan = children[0]
                try:
                    retried = next(arg for arg in orphan.cmdline() if arg.endswith(".blend"))
                except psutil.Error:  # it ended just now: try the next one
                    continue
                os.kill(pid, signal.SIGKILL)
                killed = pid
                break
        time.sleep(0.05)
    out, err = batch.communicate(timeout=300)
    assert killed is not None, out + err
    # The kernel sent the orphaned Blender SIGTERM (PR_SET_PDEATHSIG): it is gone.
    orphan.wait(timeout=30)
    assert batch.returncode == EXIT_FAILED, out + err
    assert f"bake on 5 files on the Dask cluster at {cluster.address}" in out
    progress = [line for line in out.splitlines() if line.startswith("[")]
    assert [line.split("]")[0] for line in progress] == [f"[{i}/5" for i in range(1, 6)]
    rows = _summary(out)
    assert sorted(rows) == names
    for name in names:
        if name == "broken.blend":
            assert rows[name][1:4] == ["FAILED", str(EXIT_NO_FILE), "no"]
            assert before[name] == (tmp_path / name).read_bytes()
        else:
            assert rows[name][1:4] == ["ok", "0", "yes"], out
            assert blend_state(tmp_path / name, before[name]) == "new"  # saved once: .blend1 is the original
            assert "Farm" in appended_object(tmp_path / name, "Sphere").data.color_attributes
            assert "Farm.001" not in appended_object(tmp_path / name, "Sphere").data.color_attributes
    assert out.rstrip().endswith("4 ok, 1 failed; 4 saved")
    assert err.strip().splitlines()[-1] == "shading-models batch: error: 1 of 5 files failed"
    assert killed not in cluster.worker_pids().values()  # the nanny started a new worker
    assert rows[retried][1:4] == ["ok", "0", "yes"]  # its file was baked by another attempt
    assert leftovers(tmp_path) == []

    # A restart with --skip-done bakes nothing again; --json gives one object per file.
    saved = {name: (tmp_path / name).read_bytes() for name in names}
    command, env = launcher_command(extension, ["batch", "--scheduler", cluster.address, "--skip-done", "--json",
                                                "bake", "--model", "flat", "--name", "Farm", "--save", *names])
    again = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert again.returncode == EXIT_FAILED, again.stdout + again.stderr
    lines = [json.loads(line) for line in again.stdout.splitlines()]  # stdout: JSON lines only
    by_file = {line["file"]: line for line in lines}
    assert sorted(by_file) == names and len(lines) == len(names)
    for name in names:
        assert (tmp_path / name).read_bytes() == saved[name]
        line = by_file[name]
        assert set(line) == {"file", "status", "exit", "objects", "seconds", "outputs", "error"}
        if name == "broken.blend":
            assert (line["status"], line["exit"], line["objects"]) == ("failed", EXIT_NO_FILE, [])
            assert line["error"].startswith("cannot open broken.blend: File format is not supported")
        else:
            assert (line["status"], line["exit"], line["objects"], line["error"]) == ("skipped", 0, ["Sphere"], None)
    assert "Summary:" not in again.stdout


def test_a_retried_task_waits_for_the_earlier_attempt_and_does_not_redo_its_file(cluster, addon_module, tmp_path):
    """The task itself (as a worker runs it, here in this process): while the Blender of an
    earlier attempt holds the file's lock it waits; when that attempt's manifest is of the
    same run, it does not run the command again."""
    farm = importlib.import_module(addon_module.__name__ + ".addon.cli.farm")
    manifest = importlib.import_module(addon_module.__name__ + ".addon.cli.manifest")
    run_file = farm.task()
    blend = tmp_path / "a.blend"
    blend.write_bytes(b"stand-in")
    marker = tmp_path / "ran"
    command = [sys.executable, "-c", f"open({str(marker)!r}, 'a').write('ran')"]
    earlier = open(str(blend) + ".shading-models.lock", "a")  # noqa: SIM115 (released below)
    fcntl.flock(earlier.fileno(), fcntl.LOCK_EX)
    result: dict = {}
    retry = threading.Thread(target=lambda: result.update(run_file(command, "a.blend", str(tmp_path), {}, "run-1",
                                                                   "stop-test")))
    retry.start()
    retry.join(1.5)
    assert retry.is_alive() and not result  # waiting for the earlier attempt
    manifest.write(str(blend), "run-1", ["bake"], ["Sphere"], [])  # which finished the file
    fcntl.flock(earlier.fileno(), fcntl.LOCK_UN)
    earlier.close()
    retry.join(30)
    assert result["done_before"]["objects"] == ["Sphere"] and not marker.exists()
    again = run_file(command, "a.blend", str(tmp_path), {}, "run-2", "stop-test")  # another run: it runs
    assert again["code"] == 0 and marker.read_text() == "ran"
    missing = run_file(command, "missing.blend", str(tmp_path), {}, "run-2", "stop-test")  # the command says why
    assert missing["code"] == 0 and marker.read_text() == "ranran"
    assert not (tmp_path / "missing.blend.shading-models.lock").exists()  # nothing is left beside a missing file


def test_sigterm_to_a_cluster_batch_stops_its_running_files_in_order(cluster, extension, tmp_path):
    before = _library(tmp_path, 3)
    names = sorted(n for n in before if n != "broken.blend")
    command, env = launcher_command(extension, ["batch", "--scheduler", cluster.address, "bake", "--target", "image",
                                                "--resolution", "2048", "--save", *names])
    batch = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and batch.poll() is None:
        if any(_children_running(pid) for pid in cluster.worker_pids().values()):
            break
        time.sleep(0.05)
    batch.send_signal(signal.SIGTERM)
    out, err = batch.communicate(timeout=300)
    assert batch.returncode == -signal.SIGTERM, out + err
    assert "stopping (SIGTERM): the running tasks stop in order" in err
    assert f"stopped by SIGTERM: of {len(names)} files" in err.strip().splitlines()[-1]
    rows = _summary(out)
    assert sorted(rows) == names
    assert {row[1] for row in rows.values()} <= {"ok", "stopped", "not"}  # "not run"
    assert any(row[1] in ("stopped", "not") for row in rows.values()), out
    for name in names:  # each unchanged, or saved whole once
        assert blend_state(tmp_path / name, before[name]) in ("old", "new")
    deadline = time.monotonic() + 30  # no Blender goes on without the batch
    while any(_children_running(pid) for pid in cluster.worker_pids().values()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_children_running(pid) for pid in cluster.worker_pids().values())
    assert leftovers(tmp_path) == []


def test_a_scheduler_that_cannot_be_reached_is_a_clear_error_within_seconds(run, tmp_path):
    make_scene(tmp_path / "a.blend")
    port = _free_port()  # nothing listens there
    started = time.monotonic()
    done = run("batch", "--scheduler", f"tcp://127.0.0.1:{port}", "bake", "--model", "flat", "a.blend")
    seconds = time.monotonic() - started
    assert done.returncode == EXIT_SCHEDULER, done.stdout + done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(
        f"shading-models batch: error: cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 5 s"
    )
    assert seconds < 15  # 5 s of trying, plus the launcher's start
    assert (tmp_path / "a.blend").read_bytes() and not (tmp_path / "a.blend1").exists()


def test_skip_done_reruns_what_changed_and_json_names_the_outputs(run, tmp_path):
    """Locally: the manifest beside each .blend makes --skip-done skip it; an edited .blend, a
    deleted output or other options make it run again."""
    make_scene(tmp_path / "a.blend")
    (tmp_path / "b.blend").write_bytes((tmp_path / "a.blend").read_bytes())
    bake = ["bake", "--target", "image", "--resolution", "64", "--output", "//out/{blend}_{object}.png"]
    first = run("batch", "--json", *bake, "a.blend", "b.blend")
    assert first.returncode == 0, first.stdout + first.stderr
    lines = {line["file"]: line for line in map(json.loads, first.stdout.splitlines())}  # JSON lines only
    assert "shading-models batch: bake on 2 files" in first.stderr
    for name in ("a", "b"):
        assert lines[f"{name}.blend"]["status"] == "ok"
        assert lines[f"{name}.blend"]["outputs"] == [str(tmp_path / "out" / f"{name}_Sphere.png")]
        assert (tmp_path / f"{name}.blend.shading-models.json").is_file()
    (tmp_path / "out" / "b_Sphere.png").unlink()
    again = run("batch", "--skip-done", *bake, "a.blend", "b.blend")
    assert again.returncode == 0, again.stdout + again.stderr
    assert "[1/2] a.blend: skipped: done already" in again.stdout
    assert "bake on 1 file, 1 at a time (1 done already)" in again.stdout
    assert (tmp_path / "out" / "b_Sphere.png").is_file()
    other = run("batch", "--skip-done", *bake, "--margin", "2", "a.blend", "b.blend")  # other options: both run
    assert other.returncode == 0, other.stdout + other.stderr
    assert "skipped" not in other.stdout and "1 ok" not in other.stdout and "2 ok, 0 failed" in other.stdout


def test_a_batch_that_writes_nothing_leaves_no_manifest(run, tmp_path):
    """Without --save or --output nothing reaches disk, so no record is left beside the file
    (the bake changed the open file only, and says so)."""
    make_scene(tmp_path / "a.blend")
    before = sorted(p.name for p in tmp_path.iterdir())
    done = run("batch", "bake", "a.blend")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "; nothing saved: add --save" in done.stdout  # in the summary's line of the file
    assert sorted(p.name for p in tmp_path.iterdir()) == before
