"""``ecl view TARGET [--save OUT.rrd] [--serve [--bind ADDR] [--port P] [--grpc-port Q]]``:
watch an episode in the Rerun viewer (:func:`ecl_sim.viewer.view`).

``python -m tools.view_cmd ...`` takes the same arguments; a bad target, address or
port is printed as ``ecl view: ...`` (exit 2).
"""

from __future__ import annotations

import sys

from ecl_sim.viewer import DEFAULT_BIND, GRPC_PORT, WEB_PORT, ViewError, view


class ViewFailure(ValueError):
    """A target, address or port ``ecl view`` refused (``ecl`` prints it as one line,
    exit 2)."""


def add_view_arguments(parser) -> None:
    """The ``ecl view`` arguments."""
    parser.add_argument("target", help="an .rrd file, a demonstration folder (traj_data.json) "
                                       "or an evaluation-episode .json")
    parser.add_argument("--save", metavar="OUT.rrd", default=None,
                        help="write the recording to OUT.rrd instead of opening a viewer")
    parser.add_argument("--serve", action="store_true",
                        help="serve the web viewer (http://ADDR:PORT, ADDR from --bind) "
                             "instead of the native viewer")
    parser.add_argument("--bind", metavar="ADDR", default=DEFAULT_BIND,
                        help="IP address the served viewer listens on (--serve); default "
                             f"{DEFAULT_BIND}, this machine only; 0.0.0.0 or :: for every "
                             "network interface")
    parser.add_argument("--port", "--web-port", dest="port", type=int, default=WEB_PORT,
                        help=f"web viewer HTTP port (--serve; default {WEB_PORT})")
    parser.add_argument("--grpc-port", type=int, default=GRPC_PORT,
                        help="gRPC port the web viewer streams the recording from "
                             f"(--serve; default {GRPC_PORT})")


def cmd_view(args) -> None:
    """Run ``ecl view`` from parsed arguments (with ``--save``, print the recording's
    path); raises :class:`ViewFailure` on a bad target, address or port."""
    try:
        path = view(args.target, save=args.save, serve=args.serve, web_port=args.port,
                    grpc_port=args.grpc_port, bind=args.bind)
    except ViewError as e:
        raise ViewFailure(str(e)) from None
    if args.save:
        print(path)


def main(argv=None) -> int:
    """``python -m tools.view_cmd ...`` (the arguments of ``ecl view``)."""
    import argparse
    parser = argparse.ArgumentParser(prog="ecl view", description=__doc__.split("\n")[0])
    add_view_arguments(parser)
    args = parser.parse_args(argv)
    try:
        cmd_view(args)
    except ViewFailure as e:
        print(f"ecl view: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
