"""`gyroval rate` and `gyroval tune`: the gyroscope's quantities (bodies in
validation.rate_command and validation.tune_command)."""

from __future__ import annotations

import argparse

from gyroval.validation.cli_common import (
    device_params as _device, emit as _emit)


def cmd_rate(args: argparse.Namespace) -> None:
    """Rate response by continuation in Omega (body: validation.rate_command)."""
    from gyroval.validation import rate_command

    _emit(args, *rate_command.run(args, _device(args)))


def cmd_tune(args: argparse.Namespace) -> None:
    """Mode matching by electrostatic tuning (body: validation.tune_command)."""
    from gyroval.validation import tune_command

    _emit(args, *tune_command.run(args, _device(args)))
