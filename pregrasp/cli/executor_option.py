"""``--ray-address ADDR``: the one command-line switch of the executor, shared by the stage commands
that fan out (``datagen``, ``train labels``, ``plan-stage``).

A stage command adds the option with :func:`add_executor_options` and passes its resolved params
through :func:`apply_executor_options`, which returns them with ``executor.backend: ray`` and
``executor.ray_address: ADDR`` when the option was given, and unchanged otherwise. The executor
is not part of any stage's params hash, so switching backends never invalidates finished work.
"""

from __future__ import annotations

import argparse


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ray-address", metavar="ADDR", default=None,
                        help="run the work items on Ray: 'local' (a private instance of executor.workers CPUs), "
                             "'auto' (the cluster of this machine), HOST:PORT or ray://HOST:PORT "
                             "(default: params.yaml's executor)")


def apply_executor_options(params: dict, args: argparse.Namespace) -> dict:
    """``params`` with the executor chosen on the command line, if one was (a new dict)."""
    address = getattr(args, "ray_address", None)
    if address is None:
        return params
    return {**params, "executor": {**(params.get("executor") or {}), "backend": "ray", "ray_address": address}}


__all__ = ["add_executor_options", "apply_executor_options"]
