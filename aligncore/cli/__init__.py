"""The ``aligncore`` command line: argument parsing on top of the public Python API."""

from .main import build_parser as build_parser
from .main import main as main
