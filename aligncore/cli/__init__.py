"""The ``aligncore`` command line: argument parsing on top of the public Python API."""

from .parser import build_parser as build_parser
from .parser import main as main
