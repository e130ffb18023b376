"""NAOqi endpoint URLs, ``tcp://HOST:PORT``: the one check of ``serve --listen`` and
``play --url`` (pure; no qi needed)."""

from __future__ import annotations

import ipaddress
import re

from topo_nao.errors import TopoNaoError, one_line

DEFAULT_LISTEN = "tcp://127.0.0.1:9559"
"""Where the first served robot listens by default (NAOqi's port, the loopback address)."""

_URL = re.compile(r"^tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]{1,253}):([0-9]{1,5})$")


class EndpointError(TopoNaoError):
    """An endpoint that cannot be used (a bad URL, a port taken): exit 2, one line."""


def parse_url(url: str, flag: str, any_port: bool = False) -> tuple[str, int]:
    """(host, port) of ``tcp://HOST:PORT`` (an IPv6 host in brackets); ``flag`` names where
    the URL came from in the message (``--listen``, ``--url``). Port 0 (any free port) only
    with ``any_port`` (an endpoint to listen on, not one to connect to).

    Raises:
        EndpointError: not such a URL, a port outside 0-65535 (or 0 without ``any_port``).
    """
    m = _URL.match(url or "") if isinstance(url, str) else None
    if m is None:
        raise EndpointError(f"{one_line(str(url))[:80]}: {flag}: expected tcp://HOST:PORT (e.g. {DEFAULT_LISTEN})")
    port = int(m.group(2))
    if port > 65535:
        raise EndpointError(f"{url}: {flag}: port {port} is outside 0-65535")
    if port == 0 and not any_port:
        raise EndpointError(f"{url}: {flag}: port 0 is no endpoint to connect to (give the port the robot listens on)")
    return m.group(1), port


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
