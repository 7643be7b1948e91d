"""``batch --scheduler``: the batch on a real local Dask cluster (a scheduler and two worker
processes on 127.0.0.1, started here with the venv's ``dask`` command), and the manifest
behind ``--skip-done`` and ``--json`` (docs/farm.md).

Every run is the real launcher in a subprocess; every .blend is checked afterwards with
``blend_state``: it opens, and holds its old bytes or exactly one save (its ``.blend1`` is
the file from before the batch, which a second save would have rotated away).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from distributed import Client

from launcher import Lines, appended_object, blend_state, launcher_command, leftovers, make_scene

EXIT_FAILED, EXIT_NO_FILE, EXIT_SCHEDULER = 1, 3, 6
DASK = Path(sys.executable).parent / "dask"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes (one thread each, under a nanny that
    restarts a killed worker), and a client to watch them. ``workers``: a command prefix
    for each worker (``[]``: none; ``["unshare", …]``: one that sees other mounts)."""

    def __init__(self, folder: Path, workers: tuple[tuple[str, ...], ...] = ((), ())):
        self.address = f"tcp://127.0.0.1:{_free_port()}"
        port = self.address.rsplit(":", 1)[1]
        self.logs = folder
        self.processes = [self._start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", port,
                                      "--no-dashboard")]
        self.client = Client(self.address, timeout=30)
        self.processes += [self._start(f"worker{i}", "worker", self.address, "--nthreads", "1", "--host", "127.0.0.1",
                                       "--no-dashboard", "--name", f"w{i}", prefix=prefix)
                           for i, prefix in enumerate(workers)]
        if workers:
            self.client.wait_for_workers(len(workers), timeout=60)

    def _start(self, log: str, *args: str, prefix: tuple[str, ...] = ()) -> subprocess.Popen:
        stream = open(self.logs / f"{log}.log", "w")  # noqa: SIM115 (closed with the process)
        return subprocess.Popen([*prefix, str(DASK), *args], stdout=stream, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, process_group=0)

    def worker_pids(self) -> dict[str, int]:
        """The pid of each worker process (the one that runs the tasks), by address."""
        return self.client.run(os.getpid)

    def close(self) -> None:
        with contextlib.suppress(Exception):  # a test may have killed the scheduler
            self.client.close(timeout=5)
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


def test_a_retried_task_waits_for_the_earlier_attempt_and_does_not_redo_its_file(extension, tmp_path, installed):
    """A retried farm task's command (as a worker runs it: the launcher with the batch's run
    id): while the Blender of an earlier attempt holds the .blend (here this process) it waits
    and says so; when that attempt's record is of the same run and the file is as it left
    it, it does not bake again; in another run it bakes."""
    manifest = installed("addon.cli.manifest")
    blend = make_scene(tmp_path / "a.blend")
    argv = ["bake", "--model", "flat", "--name", "Retried", "--save"]
    command, env = launcher_command(extension, [str(blend), *argv])
    earlier = open(blend, "rb")  # noqa: SIM115 (released below)
    fcntl.flock(earlier.fileno(), fcntl.LOCK_EX)

    def attempt() -> subprocess.Popen:
        process = subprocess.Popen(command, cwd=tmp_path, env={**env, manifest.RUN_VARIABLE: "run-1"},
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        waiting = process.stdout.readline()
        assert waiting.startswith("Info: waiting for a.blend: another run holds it"), waiting
        return process

    stopped = attempt()  # a stop signal while it waits ends it at once
    stopped.send_signal(signal.SIGTERM)
    out, err = stopped.communicate(timeout=120)
    assert stopped.returncode == -signal.SIGTERM, out + err
    assert err.strip().splitlines()[-1] == (f"shading-models bake: error: stopped by SIGTERM while waiting for {blend}: "
                                            "nothing was done")
    retry = attempt()
    time.sleep(1.0)
    assert retry.poll() is None  # still waiting
    digest = manifest.digest(str(blend))
    manifest.write(str(blend), "run-1", argv, ["Sphere"], digest, digest, {}, [])  # the earlier attempt's record
    before = blend.read_bytes()
    fcntl.flock(earlier.fileno(), fcntl.LOCK_UN)
    earlier.close()
    out, err = retry.communicate(timeout=300)
    assert retry.returncode == 0, out + err
    assert "Info: finished by an earlier attempt of this batch (its worker died): not redone" in out
    assert blend.read_bytes() == before and not (tmp_path / "a.blend1").exists()
    again = subprocess.run(command, cwd=tmp_path, env={**env, manifest.RUN_VARIABLE: "run-2"}, capture_output=True,
                           text=True, timeout=300, check=False)  # another run: it bakes
    assert again.returncode == 0, again.stdout + again.stderr
    assert "waiting" not in again.stdout and "Retried" in appended_object(blend, "Sphere").data.color_attributes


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


def _batch(extension, cwd: Path, *args: str) -> subprocess.Popen:
    command, env = launcher_command(extension, ["batch", *args])
    return subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_a_cluster_without_workers_is_said_and_a_signal_ends_the_batch_with_json_lines(extension, tmp_path):
    """Issue 26, item 7: a scheduler with no workers waited forever and ignored SIGTERM; item
    8: with --json the duplicate-file notice went to stdout, and files that never started
    got no line. Now the batch says the cluster has no workers, a signal cancels the tasks
    no worker took, and every file has its JSON line (status "not run")."""
    cluster = Cluster(tmp_path, workers=())
    try:
        make_scene(tmp_path / "a.blend")
        (tmp_path / "b.blend").write_bytes((tmp_path / "a.blend").read_bytes())
        batch = _batch(extension, tmp_path, "--scheduler", cluster.address, "--json", "bake", "--model", "flat",
                       "--save", "a.blend", "./a.blend", "b.blend")
        errors = Lines(batch.stderr)
        if not errors.until(lambda line: "the cluster has no workers yet" in line, 60):
            batch.kill()
            pytest.fail("no word of the missing workers: " + errors.rest())
        batch.send_signal(signal.SIGTERM)
        try:
            batch.wait(timeout=60)
        except subprocess.TimeoutExpired:
            batch.kill()
            pytest.fail("the batch did not end on SIGTERM: " + errors.rest())
        out, err = batch.stdout.read(), errors.rest()
    finally:
        cluster.close()
    assert batch.returncode == -signal.SIGTERM, out + err
    lines = [json.loads(line) for line in out.splitlines()]  # stdout holds JSON lines only
    assert [(line["file"], line["status"], line["exit"]) for line in lines] == [
        ("a.blend", "not run", None), ("b.blend", "not run", None)]
    assert "./a.blend is the same file as a.blend: it runs once" in err
    assert err.strip().splitlines()[-1] == ("shading-models batch: error: stopped by SIGTERM: of 2 files, 0 saved, "
                                            "0 not saved, 2 never started")
    assert not (tmp_path / "a.blend1").exists() and not (tmp_path / "b.blend1").exists()


@pytest.mark.slow
def test_a_scheduler_killed_mid_batch_ends_it_with_a_summary_of_what_was_saved(extension, tmp_path):
    """Issue 26, item 7: a killed scheduler ended the batch with a traceback and no summary,
    hiding a file that was saved. Now the summary says what the files' manifests say was
    finished (and saved), and the batch exits with 6."""
    cluster = Cluster(tmp_path, workers=((),))
    try:
        _library(tmp_path, 3)
        (tmp_path / "broken.blend").unlink()
        batch = _batch(extension, tmp_path, "--scheduler", cluster.address, "bake", "--model", "flat", "--save",
                       "a.blend", "b.blend", "c.blend")
        record = tmp_path / "a.blend.shading-models.json"
        deadline = time.monotonic() + 120
        while not record.exists() and batch.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert record.exists(), "".join(batch.communicate())
        os.killpg(cluster.processes[0].pid, signal.SIGKILL)  # the scheduler, as the first file ends
        out, err = batch.communicate(timeout=120)
    finally:
        cluster.close()
    assert batch.returncode == EXIT_SCHEDULER, out + err
    assert "Traceback" not in out + err
    rows = _summary(out)
    assert rows["a.blend"][1:4] == ["ok", "0", "yes"], out
    for name in ("b.blend", "c.blend"):  # unknown, or finished before the scheduler died
        assert rows[name][1] in ("ok", "FAILED") and (rows[name][1] == "ok") == (tmp_path / f"{name}1").exists(), out
    assert err.strip().splitlines()[-1].startswith(
        f"shading-models batch: error: the Dask scheduler at {cluster.address} was lost while the batch ran")
    assert leftovers(tmp_path) == []


def _can_hide_folders() -> bool:
    done = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs tmpfs /mnt"], capture_output=True, check=False)
    return done.returncode == 0


@pytest.mark.slow
@pytest.mark.skipif(not _can_hide_folders(), reason="needs unshare -m and mount (root) to give a worker other mounts")
def test_a_worker_that_cannot_see_the_storage_hands_its_files_on_and_a_timeout_stops_a_task(extension, tmp_path):
    """Issue 26, item 9: a worker that cannot see the files took most tasks and failed them
    at once without naming itself, and a worker without the batch's folder failed even
    files given by absolute paths. Here one worker has a tmpfs over the batch's folder:
    files there are handed to the other worker, naming the blind one; files elsewhere, by
    absolute path, run on either. Item 7: --timeout stops a task's Blender."""
    shot, assets = tmp_path / "shot", tmp_path / "assets"
    work = shot / "work"  # the batch's folder: the blind worker has no such folder
    work.mkdir(parents=True)
    assets.mkdir()
    hidden = ("unshare", "-m", "sh", "-c", f"mount -t tmpfs tmpfs {shot} && exec \"$0\" \"$@\"")
    cluster = Cluster(tmp_path, workers=((), hidden))
    blind = next(address for address, info in cluster.client.scheduler_info()["workers"].items() if info["name"] == "w1")
    try:
        first = make_scene(shot / "a.blend")
        for name in ("b", "c", "d"):
            (shot / f"{name}.blend").write_bytes(first.read_bytes())
        for name in ("x", "y"):
            (assets / f"{name}.blend").write_bytes(first.read_bytes())
        here = _batch(extension, work, "--scheduler", cluster.address, "bake", "--model", "flat", "--save",
                      "../a.blend", "../b.blend", "../c.blend", "../d.blend")
        out, err = here.communicate(timeout=300)
        assert here.returncode == 0, out + err
        assert f"the worker {blind} on " in err and "the folder the batch was started in" in err, err
        assert "memory limit" in err and "covers the Dask worker process, not the Blender each task starts" in err
        assert out.rstrip().endswith("4 ok, 0 failed; 4 saved"), out
        elsewhere = _batch(extension, work, "--scheduler", cluster.address, "bake", "--model", "flat", "--save",
                           str(assets / "x.blend"), str(assets / "y.blend"))
        out, err = elsewhere.communicate(timeout=300)
        assert elsewhere.returncode == 0, out + err
        assert "cannot see" not in err and out.rstrip().endswith("2 ok, 0 failed; 2 saved"), out + err
        slow = _batch(extension, work, "--scheduler", cluster.address, "--timeout", "2", "bake", "--target", "image",
                      "--resolution", "4096", "--margin", "0", str(assets / "x.blend"))
        out, err = slow.communicate(timeout=300)
    finally:
        cluster.close()
    assert slow.returncode == EXIT_FAILED, out + err
    row = _summary(out)[str(assets / "x.blend")]
    assert row[1] == "FAILED" and "timed out after 2 s (--timeout)" in out, out
    assert leftovers(tmp_path) == []
