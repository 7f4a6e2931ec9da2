"""The dask backend against a dask.distributed LocalCluster on loopback with two worker processes:
results identical to the local backend's with the same chunking; the missing extra is reported."""
from __future__ import annotations

import builtins

import numpy as np
import pytest

from mdlsim.stdlib.sweep import METRICS, SweepError, sweep

from .conftest import BASIC, FLEX, load

distributed = pytest.importorskip("dask.distributed")
COMPARED = [m for m in METRICS if m != "wall_time_s"]


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cl:
        yield cl


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster) as c:
        yield c


@pytest.mark.parametrize("path, params, chunk", [
    (BASIC, ["i[1]=12:14:3", "i[2]=6.0,7.0", "m=1500,1700"], 5),
    (FLEX, ["i[1]=12,14", "i[2]=6.0,7.0"], 2),
])
def test_dask_equals_local(client, path, params, chunk):
    local = sweep(load(path), "NEDC", params, driver="smooth:a=2", chunk=chunk, workers=1, progress=False)
    remote = sweep(load(path), "NEDC", params, driver="smooth:a=2", chunk=chunk, backend="dask", scheduler=client,
                   progress=False)
    assert remote.info["backend"] == "dask" and remote.info["workers"] == 2
    assert remote.info["n_chunks"] == local.info["n_chunks"]
    assert list(remote.columns) == list(local.columns)
    for name in local.columns:
        if name != "wall_time_s":
            assert np.array_equal(remote[name], local[name]), name      # bit-identical
    assert remote.errors == local.errors
    # both workers took part
    assert len(client.run(lambda: 1)) == 2


def test_scheduler_address(cluster):
    """--scheduler tcp://HOST:PORT: a Client connects to the running scheduler."""
    address = cluster.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    local = sweep(load(BASIC), "NEDC", ["r=0.28,0.3,0.32"], driver="smooth:a=2", chunk=2, progress=False)
    remote = sweep(load(BASIC), "NEDC", ["r=0.28,0.3,0.32"], driver="smooth:a=2", chunk=2, backend="dask",
                   scheduler=address, progress=False)
    for name in COMPARED:
        assert np.array_equal(remote[name], local[name]), name


def test_cli_dask_backend(cluster, cli, tmp_path):
    out = tmp_path / "d.csv"
    rc, stdout, stderr = cli("sweep", BASIC, "--driver", "smooth:a=2", "--param", "i[5]=2.5,2.9",
                             "--backend", "dask", "--scheduler", cluster.scheduler_address, "--csv", out)
    assert rc == 0, stderr
    assert "backend dask" in stdout and len(out.read_text().splitlines()) == 3


def test_dask_needs_a_module_with_its_source(client):
    module = load(BASIC, "inverse")
    module_without_file = type(module)("anonymous")
    module_without_file.__dict__.update({k: v for k, v in vars(module).items() if k not in ("SOURCE", "__file__")})
    with pytest.raises(SweepError, match="module loaded from a file"):
        sweep(module_without_file, "NEDC", ["r=0.3"], driver="smooth:a=2", backend="dask", scheduler=client,
              progress=False)


def test_missing_extra_is_named(monkeypatch):
    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name == "dask" or name.startswith("dask."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    module = load(BASIC)
    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(SweepError, match=r"pip install 'mdlsim\[dask\]'"):
        sweep(module, "NEDC", ["r=0.3"], driver="smooth:a=2", backend="dask", progress=False)
