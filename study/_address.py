"""Socket addresses the user types (``udp://HOST:PORT``, ``tcp://HOST:PORT``, ``HOST:PORT``), checked in one place.

A port outside 0-65535 reaches the socket library as an ``OverflowError``
traceback, and one that is not a number as a ``ValueError``; every command that
takes an address parses it here first, so the user gets one line naming it.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass

MAX_PORT = 65535
"""The largest TCP or UDP port."""


@dataclass(frozen=True)
class Address:
    """A parsed ``[scheme://]HOST:PORT``."""

    scheme: str
    """The scheme before ``://`` (``""`` when there is none)."""
    host: str
    """The host name or IP address (IPv6 without its brackets)."""
    port: int


def parse_address(text: str, *, default_port: int | None = None, any_port: bool = False) -> Address:
    """The scheme, host and port of ``[scheme://]HOST[:PORT]`` (IPv6 hosts in brackets: ``[::1]:9559``).

    Parameters
    ----------
    text : str
        The address as the user typed it.
    default_port : int, optional
        The port when ``text`` names none (without one, a port is required).
    any_port : bool
        Accept port 0, "any free port" (for an address to listen on).

    Returns
    -------
    Address

    Raises
    ------
    ValueError
        What was expected, for the caller to put after the flag or key it came from.

    Examples
    --------
    >>> parse_address("udp://127.0.0.1:5005")
    Address(scheme='udp', host='127.0.0.1', port=5005)
    >>> parse_address("nao.local", default_port=9559)
    Address(scheme='', host='nao.local', port=9559)
    >>> parse_address("udp://127.0.0.1:99999")
    Traceback (most recent call last):
    ValueError: expected a port 1-65535, got 99999
    """
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "", text
    if rest.startswith("["):
        host, _, tail = rest[1:].partition("]")
        if tail and not tail.startswith(":"):
            raise ValueError("expected [IPv6]:PORT")
        port_text = tail[1:] if tail else None
    else:
        host, sep, port_text_found = rest.rpartition(":")
        port_text = port_text_found if sep else None
        if not sep:
            host = rest
    lowest = 0 if any_port else 1
    expected = f"a port {lowest}-{MAX_PORT}" + (" (0: any free port)" if any_port else "")
    if not host:
        raise ValueError("expected HOST:PORT, got no host")
    if port_text is None:
        if default_port is None:
            raise ValueError(f"expected HOST:PORT with {expected}, got no port")
        return Address(scheme, host, default_port)
    if not port_text.isascii() or not port_text.isdigit():
        raise ValueError(f"expected {expected}, got {port_text!r}")
    port = int(port_text)
    if not lowest <= port <= MAX_PORT:
        raise ValueError(f"expected {expected}, got {port}")
    return Address(scheme, host, port)


def service_url(text: str, default_port: int, schemes: tuple[str, str]) -> tuple[str, Address]:
    """``scheme://HOST:PORT`` of a service's address (a bare host gets the first scheme and ``default_port``).

    Raises
    ------
    ValueError
        What was expected, for the caller to put after the flag it came from.

    Examples
    --------
    >>> service_url("10.0.0.7", 9090, ("ws", "wss"))[0], service_url("[::1]:9600", 9559, ("tcp", "tcps"))[0]
    ('ws://10.0.0.7:9090', 'tcp://[::1]:9600')
    >>> service_url("http://robot", 9090, ("ws", "wss"))
    Traceback (most recent call last):
    ValueError: expected ws://HOST:PORT (or wss://), got the scheme http://
    """
    plain, secure = schemes
    try:
        address = parse_address(text, default_port=default_port)
    except ValueError as error:
        raise ValueError(f"{error} ({plain}://HOST:PORT)") from None
    scheme = address.scheme or plain
    if scheme not in schemes:
        raise ValueError(f"expected {plain}://HOST:PORT (or {secure}://), got the scheme {scheme}://")
    host = f"[{address.host}]" if ":" in address.host else address.host
    return f"{scheme}://{host}:{address.port}", address


def reachable(address: Address, timeout_s: float) -> str | None:
    """Why nothing accepts a TCP connection at ``address`` within ``timeout_s`` seconds, or None when it does.

    The connection is closed at once: this only checks that something listens there.
    """
    try:
        with socket.create_connection((address.host, address.port), timeout=timeout_s):
            return None
    except TimeoutError:
        return f"no answer in {timeout_s:g} s"
    except socket.gaierror as error:
        return f"unknown host ({error.strerror or error})"
    except OSError as error:
        return (error.strerror or str(error)).lower()


__all__ = ["MAX_PORT", "Address", "parse_address", "reachable", "service_url"]
