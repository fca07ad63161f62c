"""Studies from YAML: configuration, parallel resumable runner, results on disk."""

from __future__ import annotations

import argparse


def add_study_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="study YAML file")
    p.set_defaults(func=_not_yet)


def add_plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", help="output folder of a study")
    p.set_defaults(func=_not_yet)


def _not_yet(args) -> None:
    raise NotImplementedError("studies are not implemented yet")
