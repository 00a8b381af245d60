"""The ``dp-hev`` command line: one module per command, the common options defined once (:mod:`.options`).

Every user error (bad file, bad argument, infeasible mission, existing or incomplete store) ends with
one line ``dp-hev: error: ...`` on stderr and exit status 2; Ctrl-C ends with status 130. Nothing is
left half-written: stores are written under a temporary name and renamed into place when complete.
A command module imports what it needs inside ``run``: ``dp-hev --help`` loads none of the numerical stack.

May use every room: it is the top of the data flow, and nothing in dp_hev imports it.
"""

from .app import build_parser, main, script

__all__ = ["main", "build_parser", "script"]
