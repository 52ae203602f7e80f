"""`gyroval params`: the effective device parameters as TOML (the --params format)."""

from __future__ import annotations

import argparse

from gyroval.validation.cli.common import add_device_options, device_params

NAME = 'params'
HELP = 'print the effective device parameters as TOML (the --params format)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)


def run(args: argparse.Namespace) -> None:
    args.outputs.append(device_params(args).to_toml())
