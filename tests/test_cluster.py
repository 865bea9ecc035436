"""`warpfly tune --workers`: a round's candidates split into slices flown as Ray tasks give the result of one
local batch (candidates fly independently), with the progress bar's full count."""

import subprocess
import sys

import numpy as np
import pytest

from warpfly import tune

ray = pytest.importorskip("ray", reason="Ray is the [cluster] extra")

OBJECTIVE = """
[search]
species = "ageha"
coefficients = "wang2004"
candidates = 10
rounds = 2
seconds = 0.5
seed = 5
table1_protocol = "fixed"

[parameters]
pitch_lag = [-0.5, 0.5]
downstroke_fraction = [0.4, 0.6]

[[target]]
flight = "table1.B"
measure = "speed"
at_s = 0.5
min = -10.0
max = 10.0
"""


@pytest.fixture(scope="module")
def objective(tmp_path_factory):
    path = tmp_path_factory.mktemp("tune") / "objective.toml"
    path.write_text(OBJECTIVE)
    return path


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_slices_on_ray_give_the_local_batch_result(objective, local_ray):
    """Three slices per round (uneven: 4 + 3 + 3) on two workers: the same candidates, scores and values as one
    batch, bit for bit on the CPU, and the progress bar reaches its total."""
    from warpfly.cluster import tune_on_ray

    obj = tune.load_objective(objective)
    local = tune.run(obj)
    ticks = []
    remote = tune_on_ray(obj, slices=3, progress=ticks.append)
    assert remote.params == local.params
    np.testing.assert_array_equal(remote.scores, local.scores)
    for label, v in local.values.items():
        np.testing.assert_array_equal(remote.values[label], v)
    assert sum(ticks) == obj.samples() * obj.search.rounds and min(ticks) >= 0
    assert tune.result_toml(remote) == tune.result_toml(local)


def test_cli_workers_writes_what_a_local_run_writes(objective, tmp_path):
    """`warpfly tune OBJ --workers 2` (its own local Ray) writes the species TOML a run without it writes."""
    outs = []
    for extra in ([], ["--workers", "2"]):
        out = tmp_path / f"tuned{len(extra)}.toml"
        r = subprocess.run([sys.executable, "-m", "warpfly.cli", "tune", str(objective), "--out", str(out), "-q", *extra],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        outs.append(out.read_text())
    assert outs[0] == outs[1]


def test_gpus_per_task_without_workers_is_refused_before_any_work(objective, tmp_path):
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "tune", str(objective), "--out", str(tmp_path / "t.toml"),
                        "--gpus-per-task", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--gpus-per-task 1.0: only with --workers or --ray" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "t.toml").exists()


class _Server:
    """A TCP server on a free local port that accepts and then either says ``reply`` and closes, or says nothing
    (``reply`` None) and holds the connection: something listening there that is not a Ray cluster."""

    def __init__(self, reply: bytes | None):
        import socket
        import threading

        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.reply, self.held = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            if self.reply is None:
                self.held.append(conn)
            else:
                conn.recv(64)
                conn.sendall(self.reply)
                conn.close()

    def close(self):
        for c in self.held:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("address, message", [
    ("localhost", "not a Ray address"), ("http://10.0.0.1:6379", "not a Ray address"),
    ("10.0.0.1:99999", "not a Ray address"), ("ray://host:port", "not a Ray address"),
    ("10.0.0.1:65536", "not a Ray address"), ("10.0.0.1:0", "not a Ray address")])
def test_a_malformed_ray_address_is_refused(address, message):
    from warpfly.cluster import check_address
    from warpfly.errors import ConfigError

    with pytest.raises(ConfigError, match=f"--ray = '{address}': {message}"):
        check_address(address)


def test_the_largest_port_is_an_address():
    """Port 65535, just inside the bound, is a well-formed address: what refuses it is that nothing answers there."""
    from warpfly.cluster import check_address
    from warpfly.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        check_address("127.0.0.1:65535", timeout=1.0)
    assert "not a Ray address" not in str(e.value) and "127.0.0.1:65535" in str(e.value)


def test_a_ray_address_that_is_not_a_ray_cluster_is_refused_at_once():
    """Nothing listening (connection refused), an HTTP/1.1 server (not gRPC) and a server that accepts and never
    answers (refused after the timeout, not Ray's minute of retries) are each refused naming the address; a server
    that answers an HTTP/2 preface with a SETTINGS frame (what Ray's gRPC servers do) passes."""
    import socket
    import time

    from warpfly.cluster import check_address
    from warpfly.errors import ConfigError

    free = socket.create_server(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()
    with pytest.raises(ConfigError, match=f"--ray = '127.0.0.1:{port}': cannot connect"):
        check_address(f"127.0.0.1:{port}")
    web = _Server(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
    silent = _Server(None)
    grpc = _Server(b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")  # an empty SETTINGS frame on stream 0
    try:
        with pytest.raises(ConfigError, match="is not a Ray cluster"):
            check_address(f"127.0.0.1:{web.port}")
        t0 = time.monotonic()
        with pytest.raises(ConfigError, match=f"ray://127.0.0.1:{silent.port}'.*no Ray cluster answered there "
                                              "within 1 s"):
            check_address(f"ray://127.0.0.1:{silent.port}", timeout=1.0)
        assert time.monotonic() - t0 < 30.0  # (not Ray's own retries: a refusal, whatever the machine's load)
        check_address(f"127.0.0.1:{grpc.port}")
    finally:
        for s in (web, silent, grpc):
            s.close()


@pytest.mark.parametrize("command", ["sweep", "render", "tune"])
def test_cli_refuses_a_ray_address_that_is_not_ray_before_any_work(tmp_path, command):
    """`--ray HOST:PORT` where an HTTP server listens: one line naming the address, exit 2, no output written, for
    each command that takes --ray."""
    from small_world import small_scene_file

    web = _Server(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
    address = f"127.0.0.1:{web.port}"
    scene = small_scene_file(tmp_path)
    if command == "sweep":
        sweep = tmp_path / "s.toml"
        sweep.write_text(f'name = "t"\nscene = "{scene.name}"\nseconds = 0.1\nfps = 30.0\n[axes]\n'
                         '"population.seed" = [1, 2]\n')
        args, out = ["sweep", str(sweep), "--out", str(tmp_path / "o")], tmp_path / "o"
    elif command == "render":
        args, out = ["render", str(scene), "--chunks", "2", "--out", str(tmp_path / "o.mp4")], tmp_path / "o.mp4"
    else:
        obj = tmp_path / "obj.toml"
        obj.write_text(OBJECTIVE)
        args, out = ["tune", str(obj), "--out", str(tmp_path / "o.toml")], tmp_path / "o.toml"
    try:
        r = subprocess.run([sys.executable, "-m", "warpfly.cli", *args, "--ray", address, "-q"], capture_output=True,
                           text=True, timeout=120)
    finally:
        web.close()
    assert r.returncode == 2, r.stderr
    assert f"--ray = '{address}': the server there is not a Ray cluster" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
