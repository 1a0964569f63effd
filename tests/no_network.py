"""A guard under which no socket of any family can be made and no name can be resolved.

The hostile tests run every reader under it, in the test's process and in the Python child
processes they start (not in the programs those start in turn: node, the xatlas worker).
Patching ``connect`` alone let a reader that sent a UDP datagram (``sendto`` needs no
connection) pass; here the socket cannot even be created, nor a pair of them, nor one wrapped
round an existing descriptor, and the resolver functions (which send DNS datagrams from C) are
refused too. Every attempt is also recorded, so a reader that swallows the exception (a broad
``except``) is caught all the same. AF_UNIX is refused with the rest: nothing a reader does in
the test's process needs a socket pair (subprocesses talk through pipes).
"""

from __future__ import annotations

import _socket
import socket
from collections.abc import Callable


class NetworkAttempt(AssertionError):
    """A socket was made, or a name resolved, under the guard."""


def install() -> tuple[list[str], Callable[[], None]]:
    """Arm the guard: the list that records every attempt, and the function that disarms it."""
    attempts: list[str] = []

    def refuse(what: str) -> Callable[..., object]:
        def refused(*args: object, **kwargs: object) -> object:
            attempts.append(f"{what}{args!r}")
            raise NetworkAttempt(f"a network call was made: {what}{args!r}")

        return refused

    def guarded_init(self: socket.socket, *args: object, **kwargs: object) -> None:
        refuse("socket.socket")(*args, **kwargs)

    patches: list[tuple[object, str, object]] = [(socket.socket, "__init__", guarded_init)]
    for module in (socket, _socket):
        for name in (
            "socket",
            "socketpair",
            "fromfd",
            "create_connection",
            "create_server",
            "getaddrinfo",
            "getnameinfo",
            "gethostbyname",
            "gethostbyname_ex",
            "gethostbyaddr",
        ):
            if hasattr(module, name) and not (module is socket and name == "socket"):
                patches.append((module, name, refuse(f"{module.__name__}.{name}")))
    # The socket module's class stays (subclasses and isinstance checks need it) but cannot be
    # instantiated; the module names of the C type under it are rebound (a reference taken
    # before the guard was armed would still work).
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    for owner, name, replacement in patches:
        setattr(owner, name, replacement)

    def uninstall() -> None:
        for owner, name, original in saved:
            setattr(owner, name, original)

    return attempts, uninstall


#: Source a child process runs first (``python -c``) to arm the guard before extrutool starts;
#: the child exits with :data:`ATTEMPT_STATUS` if anything tried the network, whatever it returned.
ATTEMPT_STATUS = 97
CHILD_PRELUDE = f"""
import sys
sys.path.insert(0, sys.argv.pop(1))
from tests.no_network import install
attempts, _ = install()
from extrutool.commands.main import main
status = main(sys.argv[1:])
if attempts:
    sys.stderr.write("network attempts: " + "; ".join(attempts) + "\\n")
    status = {ATTEMPT_STATUS}
sys.exit(status)
"""
