"""The subcommands behind `blender -b --command curved_glass` (see cli.py)."""

import argparse
import sys


def main(argv):
    print("curved_glass: command line not available yet", file=sys.stderr)
    return 2
