"""VehicleEndpoint.poll always ends: a bounded number of reads per call, a socket error ends the call
(counted), a closed endpoint raises a named error — a persistent error never spins."""

from __future__ import annotations

import errno
import threading
from collections.abc import Iterator

import pytest

from sim.endpoint import MAX_DATAGRAMS_PER_POLL, EndpointClosedError, EndpointConfig, VehicleEndpoint
from sim.ports import free_port_block
from sim.world import World, WorldConfig

_SPIN_GUARD = 10_000  # a poll that reads this often without returning is spinning


class _Spinning(BaseException):
    """Raised by the stub past _SPIN_GUARD calls, so a spinning poll fails the test instead of hanging."""


class _StubSocket:
    """recvfrom answers from ``script`` (an exception to raise or a datagram to return); past its end
    it repeats the last entry forever."""

    def __init__(self, *script: BaseException | tuple[bytes, tuple[str, int]]) -> None:
        self.script = list(script)
        self.calls = 0

    def recvfrom(self, bufsize: int) -> tuple[bytes, tuple[str, int]]:
        self.calls += 1
        if self.calls > _SPIN_GUARD:
            raise _Spinning(f"recvfrom called {self.calls} times in one poll")
        item = self.script[min(self.calls - 1, len(self.script) - 1)]
        if isinstance(item, BaseException):
            raise item
        return item

    def sendto(self, data: bytes, addr: tuple[str, int]) -> int:
        return len(data)

    def close(self) -> None:
        pass


@pytest.fixture(scope="module")
def world() -> World:
    return World(WorldConfig(n_vehicles=1))


@pytest.fixture
def endpoint(world: World) -> Iterator[VehicleEndpoint]:
    base = free_port_block(2)
    ep = VehicleEndpoint(world, 0, EndpointConfig(local_port=base, remote_port=base + 1))
    yield ep
    ep.close()


def _refused() -> OSError:
    return ConnectionRefusedError(errno.ECONNREFUSED, "Connection refused")


def test_poll_after_close_raises_at_once(endpoint: VehicleEndpoint) -> None:
    endpoint.close()
    outcome: list[BaseException | int] = []

    def target() -> None:
        try:
            outcome.append(endpoint.poll())
        except BaseException as exc:
            outcome.append(exc)

    t = threading.Thread(target=target, daemon=True)  # the spin this guards against never returns
    t.start()
    t.join(5.0)
    assert not t.is_alive(), "poll() after close() did not return within 5 s (spinning on EBADF)"
    assert len(outcome) == 1 and isinstance(outcome[0], EndpointClosedError), outcome
    assert "poll() after close()" in str(outcome[0]) and "vehicle 0" in str(outcome[0])


def test_a_repeating_socket_error_ends_the_poll(endpoint: VehicleEndpoint) -> None:
    stub = _StubSocket(_refused())  # the same error at every recvfrom
    endpoint._sock = stub  # type: ignore[assignment]
    before = endpoint.stats.send_errors
    assert endpoint.poll() == 0
    assert stub.calls == 1 and endpoint.stats.send_errors == before + 1  # counted once, no retry
    assert endpoint.poll() == 0 and stub.calls == 2  # every later poll: one read, and it returns


def test_datagrams_behind_an_error_are_read_by_the_next_poll(endpoint: VehicleEndpoint) -> None:
    junk = (b"\x00not mavlink", ("127.0.0.1", 9))
    stub = _StubSocket(_refused(), junk, junk, BlockingIOError())
    endpoint._sock = stub  # type: ignore[assignment]
    bad = endpoint.stats.bad_frames
    assert endpoint.poll() == 0  # the ICMP error from an earlier send ends this one
    assert endpoint.poll() == 2 and stub.calls == 4  # two datagrams, then nothing waiting
    assert endpoint.stats.datagrams >= 2 and endpoint.stats.bad_frames > bad  # they were acted on


def test_a_socket_closed_under_poll_raises_the_named_error(endpoint: VehicleEndpoint) -> None:
    stub = _StubSocket(OSError(errno.EBADF, "Bad file descriptor"))
    endpoint._sock = stub  # type: ignore[assignment]
    with pytest.raises(EndpointClosedError, match="socket closed under poll"):
        endpoint.poll()
    assert stub.calls == 1


def test_a_flood_is_read_at_most_max_datagrams_per_poll(endpoint: VehicleEndpoint) -> None:
    stub = _StubSocket((b"\xfe\x00", ("127.0.0.1", 9)))  # always another datagram waiting
    endpoint._sock = stub  # type: ignore[assignment]
    assert endpoint.poll(max_datagrams=7) == 7 and stub.calls == 7
    n = MAX_DATAGRAMS_PER_POLL  # the default bound
    assert endpoint.poll() == n and stub.calls == 7 + n
