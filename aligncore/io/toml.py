"""Reading TOML config files with errors that name the file."""

import tomllib
from pathlib import Path


def parse(text: str, where: str) -> dict:
    """The table of TOML ``text``; ValueError naming ``where`` if it is not valid TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{where}: not valid TOML: {e}") from None


def read(path, what: str) -> tuple:
    """(text, where) of a config file; ValueError naming ``what`` and the path if unreadable."""
    p = Path(path)
    try:
        return p.read_text(), str(p)
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{what} file {str(p)!r}: {getattr(e, 'strerror', None) or e}") from None
