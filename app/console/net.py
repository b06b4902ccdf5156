"""The console's address checks and its listening socket, without importing the web framework (the CLI starts
fast when no console is asked for).

Bound to every address (`0.0.0.0`, `::`), the console answers to the names of this machine only: loopback, its
host name and the addresses it has (an IP literal is one of them when a socket can be bound to it). Any other
name is refused, so a DNS name rebound to this machine cannot read or drive it.
"""

from __future__ import annotations

import errno
import ipaddress
import socket
from functools import lru_cache

from nicol.config.errors import ConfigError

LOOPBACK_NAMES = frozenset({"127.0.0.1", "localhost", "::1"})


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_every_address(host: str) -> bool:
    """Whether the console binds to every address of the machine (`0.0.0.0`, `::`)."""
    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


def split_host(value: str) -> tuple[str, int] | None:
    """A Host header's name (lower case, no trailing dot, IPv6 without brackets) and port (80 when none), or None
    when it is malformed."""
    name, _, port_text = value.rpartition(":")
    if not name or value.endswith("]"):  # no port
        name, port_text = value, "80"
    if name.startswith("[") and name.endswith("]"):
        name = name[1:-1]
    elif ":" in name:
        return None  # an IPv6 address without brackets is not a Host
    if not name or not port_text.isdigit() or len(port_text) > 5:
        return None
    return name.lower().rstrip("."), int(port_text)


def machine_names() -> frozenset[str]:
    """The names this machine goes by: loopback's, its host name and its fully qualified name (lower case)."""
    names = set(LOOPBACK_NAMES)
    for name in (socket.gethostname(), socket.getfqdn()):
        if name:
            names.add(name.lower().rstrip("."))
    return frozenset(names)


@lru_cache(maxsize=256)
def is_own_address(name: str) -> bool:
    """Whether `name` is an IP address of this machine: loopback, or one a socket can be bound to."""
    try:
        address = ipaddress.ip_address(name)
    except ValueError:
        return False
    if address.is_loopback:
        return True
    if address.is_unspecified or address.is_multicast:
        return False
    family = socket.AF_INET6 if address.version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind((str(address), 0))
        except OSError:
            return False
    return True


def listening_socket(host: str, port: int) -> socket.socket:
    """The console's socket, bound here so a port in use is one line before the run starts (port 0: any free)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # named TCP, so the event loop sets TCP_NODELAY on each connection (else a keep-alive answer waits ~40 ms)
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(64)
    except OSError as error:
        sock.close()
        reason = "in use" if error.errno == errno.EADDRINUSE else (error.strerror or str(error))
        raise ConfigError(f"cannot listen on {host}:{port}: {reason}", field="--console-port") from None
    sock.setblocking(False)
    return sock
