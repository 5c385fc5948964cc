"""Where the experiment's runs execute: a local process pool, or a Ray cluster.

Both call `quadpilot.runs.run(spec)` per run and report each result (or error) through
`on_result(spec, summary, error)` as it arrives. A Ray cluster must see the experiment folder at
the same path (a shared file system) and have quadpilot installed on every node.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import socket
from concurrent.futures import ProcessPoolExecutor, as_completed

from quadpilot.runs import RunSpec, run

BACKENDS = ("local", "ray")


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def run_local(specs: list[RunSpec], workers: int, on_result) -> None:
    # spawn: PyBullet and torch do not survive fork reliably.
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(run, s): s for s in specs}
        for fut in as_completed(futures):
            exc = fut.exception()
            on_result(futures[fut], None if exc else fut.result(), _error(exc) if exc else None)


def check_reachable(address: str, timeout_s: float = 3.0) -> None:
    """One clear error before Ray's own (long, retrying) connection attempts."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"--address must be HOST:PORT of a Ray head (GCS), got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise RuntimeError(
            f"cannot reach the Ray cluster at {address} ({exc.strerror or exc})"
        ) from None


def on_loopback(address: str | None) -> bool:
    """No address (the experiment's own cluster) or one on 127.0.0.1/localhost."""
    return not address or address.rpartition(":")[0] in ("127.0.0.1", "localhost")


def import_ray(loopback: bool = False):
    """loopback: the cluster (our own, or the one at --address) lives on this machine's loopback."""
    if loopback:
        # Ray resolves 127.0.0.1 to the host's outward address unless clusters are "disabled" by
        # this variable (read at import, inherited by Ray's processes): then all bind to 127.0.0.1.
        # Without it a driver looks for its local raylet at the outward address and waits forever.
        # A process that imported Ray before this point keeps Ray's default.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError:
        raise RuntimeError("--backend ray needs Ray: pip install 'quadpilot[ray]'") from None
    return ray


def run_ray(specs: list[RunSpec], workers: int, on_result, address: str | None = None) -> str:
    """-> the address of the cluster's GCS that ran the jobs."""
    ray = import_ray(loopback=on_loopback(address))
    if address:
        check_reachable(address)
        ray.init(address=address, log_to_driver=False)
    else:
        # A private single-node cluster on loopback, gone when the experiment ends.
        # address="local": never attach to a cluster found on this machine (e.g. a stale head).
        ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 _node_ip_address="127.0.0.1")
    gcs = ray.get_runtime_context().gcs_address
    try:
        remote_run = ray.remote(num_cpus=1, max_retries=0)(run)
        pending = {remote_run.remote(s): s for s in specs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(done[0])
            try:
                on_result(spec, ray.get(done[0]), None)
            except ray.exceptions.RayError as exc:
                on_result(spec, None, _error(getattr(exc, "cause", None) or exc))
    finally:
        ray.shutdown()
    return gcs
