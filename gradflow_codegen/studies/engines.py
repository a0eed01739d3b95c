"""Where chunks run: local threads (the compiled loop's own) or a Dask cluster (a
LocalCluster of worker processes, or a scheduler's address)."""

from __future__ import annotations

import socket
import struct
import time

from ..errors import UsageError
from .grid import Study
from .metrics import reduce_chunk, run_chunk, simulate_chunk

#: How long a scheduler may take to answer ($GRADFLOW_CONNECT_SECONDS overrides).
CONNECT_SECONDS = 10.0
#: Chunks a cluster holds submitted at a time (each finished one submits the next).
IN_FLIGHT = 64
#: The largest first message a Dask scheduler's handshake is allowed to announce, in bytes
#: (it is about a hundred): a peer announcing more is not a scheduler.
MAX_HANDSHAKE_BYTES = 64 * 1024


class LocalEngine:
    """Chunks one after the other in this process, each on all cores (the default). The next
    chunk's runs start, in a thread (the compiled loop releases the GIL), while this one's
    metrics are computed and its file written: at most two chunks' trajectories in memory."""

    name = "local"

    def run(self, package_path: str, spec: dict, chunks):
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(1, thread_name_prefix="gradflow-chunk") as ahead:
            pending = None
            try:
                for chunk in chunks:
                    running = ahead.submit(simulate_chunk, package_path, spec, chunk)
                    if pending is not None:
                        yield pending[0], reduce_chunk(spec, pending[0], *pending[1].result())
                    pending = (chunk, running)
                if pending is not None:
                    yield pending[0], reduce_chunk(spec, pending[0], *pending[1].result())
            finally:  # stopped early (Ctrl-C, a failed write): only the running chunk finishes
                ahead.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        pass


class DaskEngine:
    """Chunks as Dask tasks: ``tcp://host:port`` of a running scheduler, or ``local:N`` for a
    LocalCluster of N single-threaded worker processes on this machine. Workers import the
    generated package from its path (a shared filesystem, or this machine)."""

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - dask is a dependency
            raise UsageError("Dask is not installed (pip install 'dask[distributed]')",
                             field="--scheduler") from None
        from ..budget import seconds_from_environment

        seconds = seconds_from_environment("GRADFLOW_CONNECT_SECONDS", CONNECT_SECONDS)
        self.cluster = None
        self.name = address
        try:
            if address.startswith("local:"):
                workers = address[len("local:"):]
                if not workers.isdigit() or not 1 <= int(workers) <= 256:
                    raise UsageError(f"expected local:N with N from 1 to 256, got {address!r}",
                                     field="--scheduler")
                self.cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster, timeout=seconds)
            else:
                probe_scheduler(address, seconds)
                self.client = Client(address, timeout=seconds)
        except UsageError:
            raise
        except (OSError, TimeoutError, ValueError, RuntimeError) as error:
            raise UsageError(f"cannot reach the scheduler {address!r} within {seconds:g} s: "
                             f"{error}", field="--scheduler") from None

    def run(self, package_path: str, spec: dict, chunks):
        """The chunks' tables as they finish, at most IN_FLIGHT tasks submitted at a time
        (the chunks are planned as they are submitted: a study of 10^8 grid points is never
        held whole, here or on the scheduler)."""
        from distributed import as_completed

        planned, futures = iter(chunks), {}

        def submit():
            chunk = next(planned, None)
            if chunk is None:
                return None
            future = self.client.submit(run_chunk, package_path, spec, chunk, 1,
                                        key=f"gradflow-chunk-{chunk.key}", pure=False)
            futures[future] = chunk
            return future

        first = [future for future in (submit() for _ in range(IN_FLIGHT)) if future]
        finished = as_completed(first)
        try:
            for future in finished:
                chunk = futures.pop(future)
                result = future.result()
                following = submit()
                if following is not None:
                    finished.add(following)
                yield chunk, result
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def scheduler_endpoint(address: str) -> tuple[str, int]:
    """(host, port) of ``tcp://HOST:PORT`` (``[::1]`` for IPv6); UsageError otherwise."""
    expected = f"expected tcp://HOST:PORT or local:N, got {address!r}"
    if not address.startswith("tcp://"):
        raise UsageError(expected, field="--scheduler")
    host, _, port = address[len("tcp://"):].rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535 or "/" in host:
        raise UsageError(expected, field="--scheduler")
    return host, int(port)


def probe_scheduler(address: str, seconds: float) -> None:
    """Check, within ``seconds``, that a Dask scheduler answers at ``address``: it sends its
    handshake as soon as a connection opens (an 8-byte length, then that many bytes). A
    silent listener, a web server (the dashboard's port) or a peer announcing a huge message
    is refused here, before Dask's own client could wait on it for minutes."""
    host, port = scheduler_endpoint(address)
    deadline = time.monotonic() + seconds

    def received(count: int) -> bytes:
        data = b""
        while len(data) < count:
            connection.settimeout(max(deadline - time.monotonic(), 0.01))
            chunk = connection.recv(count - len(data))
            if not chunk:
                raise OSError("the peer closed the connection before a Dask handshake")
            data += chunk
        return data

    try:
        with socket.create_connection((host, port), timeout=seconds) as connection:
            announced = struct.unpack("<Q", received(8))[0]
            if not 0 < announced <= MAX_HANDSHAKE_BYTES:
                raise UsageError(f"{address!r} is not a Dask scheduler (it announced a "
                                 f"{announced}-byte first message)", field="--scheduler")
            received(announced)
    except socket.timeout:
        raise UsageError(f"cannot reach the scheduler {address!r} within {seconds:g} s: no "
                         "Dask handshake (is it a Dask scheduler's address, not its "
                         "dashboard's?)", field="--scheduler") from None
    except OSError as error:
        raise UsageError(f"cannot reach the scheduler {address!r} within {seconds:g} s: "
                         f"{error.strerror or error}", field="--scheduler") from None


def engine(scheduler: str | None):
    return LocalEngine() if scheduler is None else DaskEngine(scheduler)


def worker_spec(study: Study) -> dict:
    """What a worker needs besides the package and the chunk (picklable)."""
    from dataclasses import replace

    obstacles = study.model.objective.obstacles
    return {"mode": study.mode, "noise": study.noise, "seed": study.seed,
            "plant": study.plant, "limits": study.limits, "robot": study.robot,
            "t0": study.model.simulation.t0,
            # a fresh copy: no cached CasADi function travels to the workers
            "obstacles": None if obstacles is None else replace(obstacles)}
