"""Strict JSON for result files: a non-finite number becomes null, and the file says where and why.

Python's ``json`` writes NaN and Infinity, which are not JSON; a reader in another language
then fails on the whole file. A result that turned non-finite is written as null, and the
top-level ``non_finite_values`` lists the path of every such value.
"""

import json
import math

NON_FINITE_KEY = "non_finite_values"


def _strict(obj, path, found):
    if isinstance(obj, float) and not math.isfinite(obj):
        found.append({"path": path, "value": repr(float(obj))})
        return None
    if isinstance(obj, dict):
        return _strict_dict(obj, path, found)
    if isinstance(obj, (list, tuple)):
        return [_strict(v, f"{path}[{i}]", found) for i, v in enumerate(obj)]
    return obj


def _strict_dict(obj: dict, path: str, found: list) -> dict:
    return {k: _strict(v, f"{path}/{k}", found) for k, v in obj.items()}


def dumps(obj: dict, **kw) -> str:
    """``json.dumps`` of ``obj`` (a dict) with every non-finite float as null, listed under ``non_finite_values``.

    Example:
        >>> print(dumps({"a": 1.0, "b": [float("nan")]}))
        {"a": 1.0, "b": [null], "non_finite_values": [{"path": "/b[0]", "value": "nan"}]}

    Raises:
        TypeError: ``obj`` is not a dict.
        ValueError: ``obj`` already has the key ``non_finite_values``.
    """
    if not isinstance(obj, dict):
        raise TypeError(
            f"json_files.dumps: expected a dict (the file's top level holds {NON_FINITE_KEY!r}), got {type(obj).__name__}"
        )
    if NON_FINITE_KEY in obj:
        raise ValueError(f"json_files.dumps: {NON_FINITE_KEY!r} is the key this writer fills; the dict already has it")
    found = []
    out = _strict_dict(obj, "", found)
    if found:
        out[NON_FINITE_KEY] = found
    return json.dumps(out, allow_nan=False, **kw)
