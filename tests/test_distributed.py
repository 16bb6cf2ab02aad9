"""Sweeps on a dask.distributed cluster: a LocalCluster of 2 worker processes on loopback gives
the sweep of the local run; a chunk whose worker dies is run again; a sweep that fails writes
nothing."""

import os

import numpy as np
import pytest
from click.testing import CliRunner

from blocksim.analysis import distributed
from blocksim.cli import main
from conftest import LECTURE

dask_distributed = pytest.importorskip("dask.distributed")

TASK = LECTURE / "task_space_control.yaml"
GRID = ["--grid", "Gamma=1:20:12", "--grid", "robot.q0=[[0.3, 1.2], [0.5, 1.0]]",
        "--t-final", "0.5"]


@pytest.fixture(scope="module")
def cluster():
    with dask_distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster


def sweep(*args):
    return CliRunner().invoke(main, ["sweep", str(TASK), *GRID, *args])


def test_the_cluster_gives_the_sweep_of_the_local_run(cluster, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "remote"
    assert sweep("-o", str(local), "--keep-traces").exit_code == 0
    result = sweep("-o", str(remote), "--keep-traces", "--dask", cluster.scheduler_address,
                   "--chunk", "5")
    assert result.exit_code == 0, result.output
    assert "24 variants (12 x 2)" in result.output
    expected = np.genfromtxt(local / "sweep.csv", delimiter=",", names=True)
    got = np.genfromtxt(remote / "sweep.csv", delimiter=",", names=True)
    assert expected.dtype.names == got.dtype.names and len(got) == 24
    for name in expected.dtype.names:
        np.testing.assert_allclose(got[name], expected[name], rtol=0, atol=1e-12, err_msg=name)
    local_traces, remote_traces = np.load(local / "traces.npz"), np.load(remote / "traces.npz")
    assert remote_traces["robot.q"].shape == (501, 24, 2)
    for name in local_traces.files:
        np.testing.assert_allclose(remote_traces[name], local_traces[name], rtol=0, atol=1e-12)


def _die_first(marker, chunk):
    """The chunk's values doubled; the first call kills its worker process instead."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(1)
    return {name: 2 * value for name, value in chunk.items()}


def test_a_chunk_whose_worker_dies_is_run_again(cluster, tmp_path):
    with dask_distributed.Client(cluster) as client:
        chunks = [{"x": np.arange(3.0) + 3 * i} for i in range(4)]
        done = []
        results = distributed.map_chunks(client, _die_first, str(tmp_path / "died"), chunks,
                                         progress=done.append)
    assert (tmp_path / "died").exists()
    assert [list(r["x"]) for r in results] == [list(2 * c["x"]) for c in chunks]
    assert sorted(done) == [3, 3, 3, 3]


def test_a_failed_sweep_writes_nothing(cluster, tmp_path):
    out = tmp_path / "sweep"
    result = CliRunner().invoke(main, ["sweep", str(TASK), "--grid",
                                       "robot.q0=[[0.3, 1.2], [0.3, 0.0]]", "--t-final", "0.1",
                                       "--dask", cluster.scheduler_address, "-o", str(out)])
    assert result.exit_code == 1
    assert result.stderr.startswith("error: block 'jinv' (JacobianInverse): J(q) is singular")
    assert not out.exists()
