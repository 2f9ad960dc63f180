"""Opening a MAVLink link from its URL (`udpout:127.0.0.1:14550`, `udpin:0.0.0.0:14551`, `tcpin:127.0.0.1:5760`):
the link kinds are udp_link.py's and tcp_link.py's, what they share (peers, parsing, signing checks) link.py's."""
from __future__ import annotations

from autopilot.mavlink.link import Link, parse_url
from autopilot.mavlink.signing import Signing
from autopilot.mavlink.tcp_link import TcpInLink
from autopilot.mavlink.udp_link import UdpInLink, UdpOutLink


def open_link(url: str, system: int, component: int = 1, signing: Signing | None = None) -> Link:
    """Open one link from its URL; OSError if the socket cannot be bound, ValueError for a bad URL."""
    scheme, host, port = parse_url(url)
    cls = {"udpout": UdpOutLink, "udpin": UdpInLink, "tcpin": TcpInLink}[scheme]
    return cls(host, port, url, system, component, signing)
