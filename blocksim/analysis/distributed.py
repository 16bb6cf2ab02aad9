"""Sweeps beyond one machine: chunks of variants run on a dask.distributed cluster.

Each chunk is one batched run (blocksim.sweep.run_chunk) on a worker; the results come back
in the order of the chunks. A chunk whose worker dies is run again elsewhere (the scheduler
does so by itself), and one that raises is tried `retries` more times. dask is an optional
extra, `pip install 'blocksim[distributed]'`, imported here only, and only when asked for.
"""

from __future__ import annotations

import logging

from ..errors import DiagramError, DiagramErrors

RETRIES = 2


def client(address: str | None = None, workers: int | None = None):
    """A Client of the scheduler at `address`, or of a new cluster of `workers` local processes
    (on loopback); DiagramError when dask is not installed or the scheduler cannot be reached."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise DiagramError("--dask and --workers need dask.distributed, which is not installed",
                           hint="pip install 'blocksim[distributed]'") from None
    if address:
        try:
            return Client(address, timeout=10)
        except (OSError, TimeoutError) as error:
            raise DiagramError(f"--dask {address}: cannot reach the scheduler ({error})",
                               hint="check the address (tcp://HOST:8786) and that the "
                                    "scheduler runs") from None
    cluster = LocalCluster(n_workers=workers or 1, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster)


def _plain_errors(function):
    """`function`, with DiagramErrors raised as one DiagramError (it travels back pickled)."""
    def run(*args):
        try:
            return function(*args)
        except DiagramErrors as errors:
            raise DiagramError(str(errors)) from None
    return run


def map_chunks(dask_client, function, job, chunks: list, progress=None,
               retries: int = RETRIES) -> list:
    """[function(job, chunk) for chunk in chunks], computed on the cluster, in order.

    `progress(count)` is called as chunks finish, with how many variants each held.
    """
    from dask.distributed import as_completed

    task = _plain_errors(function)
    futures = [dask_client.submit(task, job, chunk, retries=retries, pure=False)
               for chunk in chunks]
    sizes = {future.key: len(next(iter(chunk.values()))) for future, chunk in zip(futures, chunks)}
    for future in as_completed(futures):
        if progress is not None:
            progress(sizes[future.key])
    return dask_client.gather(futures)


def close(dask_client) -> None:
    """Close the client, and the cluster if it made one."""
    cluster = getattr(dask_client, "cluster", None)
    dask_client.close()
    if cluster is not None:
        cluster.close()
