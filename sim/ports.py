"""Finding free UDP ports on the loopback interface, for tests, benchmarks and ad-hoc servers."""

from __future__ import annotations

import random
import socket


def free_port_block(n: int, host: str = "127.0.0.1") -> int:
    """A base port with ``n`` consecutive UDP ports free on ``host`` (never PX4's 14540 range).

    The ports are probed by binding and released at once, so another process could still take one
    before the caller binds it; callers bind straight away.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000:
        raise ValueError(f"n must be an integer in 1..1000, got {n!r}")
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20000, 60000 - n)
        socks: list[socket.socket] = []
        try:
            for k in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((host, base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no block of {n} free UDP ports on {host}")
