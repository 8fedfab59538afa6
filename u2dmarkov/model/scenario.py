"""Scenario files for the ``u2dmarkov`` command: geometry and parameters in JSON or TOML.

A scenario is a table of keys; ``"params"`` holds :class:`~u2dmarkov.Params` fields, the
other keys are command options (``device``, ``target``, ``altitude``, ``grid``, ``seed``,
...).  Each command states which keys it accepts; an unknown key, a malformed file or a
value of the wrong kind raises ``ValueError`` naming the file and the key.  Files are
UTF-8 (TOML requires it; JSON files are read the same way).  Options given on the command
line override the file.

Example (TOML)::

    device = [-350, -150, 0]
    target = [50, -200, 0]
    altitude = 100
    grid = 101
    [params]
    r_th = 1.5
    fading = "power"
"""
from __future__ import annotations

from pathlib import Path

from .params import Params
from ..util.checks import parse_json

__all__ = ["load_scenario", "params_from"]


def _read(path):
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read scenario file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"scenario file {str(path)!r} is not UTF-8 text (byte "
                         f"{exc.object[exc.start]:#04x} at offset {exc.start})") from None
    suffix = path.suffix.lower()
    if suffix == ".json":           # nesting bounded, a repeated key refused (JSON would
        data = parse_json(text, f"scenario file {str(path)!r}")     # keep the last one)
    elif suffix == ".toml":
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from None
    else:
        raise ValueError(f"scenario file {str(path)!r} must end in .json or .toml")
    if not isinstance(data, dict):
        raise ValueError(f"scenario file {str(path)!r} must hold a table (object) of keys, "
                         f"got {type(data).__name__}")
    return data


def load_scenario(path, allowed):
    """Read a JSON/TOML scenario and check its keys.

    Parameters
    ----------
    path : str or Path
        A ``.json`` or ``.toml`` file.
    allowed : collection of str
        Keys the command accepts besides ``"params"``.

    Returns
    -------
    dict
        The file's keys; ``"params"`` (if present) already checked against the
        :class:`Params` fields (unknown fields raise), still a plain dict.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
    ...     _ = fh.write('{"grid": 5, "params": {"r_th": 2}}')
    >>> load_scenario(fh.name, {"grid"})
    {'grid': 5, 'params': {'r_th': 2}}
    >>> os.unlink(fh.name)
    """
    data = _read(path)
    allowed = set(allowed) | {"params"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"scenario file {str(path)!r}: unknown key(s) {unknown}; "
                         f"allowed: {sorted(allowed)}")
    if "params" in data:
        if not isinstance(data["params"], dict):
            raise ValueError(f"scenario file {str(path)!r}: 'params' must be a table of "
                             "Params fields")
        params_from(data["params"], f"scenario file {str(path)!r}")
    return data


def params_from(fields, where="params"):
    """``Params(**fields)`` with any error prefixed by ``where``.

    Examples
    --------
    >>> params_from({"n_uavs": 3}).n_uavs
    3
    """
    try:
        return Params.from_dict(dict(fields))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None
