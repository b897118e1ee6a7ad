"""The checks of Python arguments, one place for every function of the package: the command
line's rules (an integer is an integer, a number is finite, a size is positive), with messages
that name the keyword the caller typed."""
import math as _math
import numbers as _numbers
import re as _re

import numpy as _np

_INT64_MAX = 2**63 - 1


def integer(value, name, low=None, high=None):
    """``value`` as an int: an integral number (Python or numpy), never a bool or a float with
    a fractional part; within ``low``..``high`` and within 64 bits. ValueError or TypeError
    naming ``name`` otherwise."""
    if isinstance(value, (bool, _np.bool_)):
        raise TypeError(f"{name}: expected an integer, got a bool")
    if isinstance(value, _numbers.Integral):
        v = int(value)
    elif isinstance(value, _numbers.Real):
        f = float(value)
        if not (_math.isfinite(f) and f == int(f)):
            raise ValueError(f"{name}: {value!r} is not an integer")
        v = int(f)
    else:
        raise TypeError(f"{name}: expected an integer, got {type(value).__name__}")
    if not -_INT64_MAX - 1 <= v <= _INT64_MAX:
        raise ValueError(f"{name}: {v} does not fit in 64 bits")
    if low is not None and v < low:
        raise ValueError(f"{name}: {v} is below {low}")
    if high is not None and v > high:
        raise ValueError(f"{name}: {v} is above {high}")
    return v


def real(value, name, low=None, high=None, low_open=False):
    """``value`` as a finite float (never a bool), within ``low``..``high`` (``low`` excluded
    when ``low_open``). ValueError or TypeError naming ``name`` otherwise."""
    if isinstance(value, (bool, _np.bool_)):
        raise TypeError(f"{name}: expected a number, got a bool")
    if not isinstance(value, _numbers.Real):
        raise TypeError(f"{name}: expected a number, got {type(value).__name__}")
    v = float(value)
    if not _math.isfinite(v):
        raise ValueError(f"{name}: {value!r} is not finite")
    if low is not None and (v <= low if low_open else v < low):
        raise ValueError(f"{name}: {v!r} is not {'above' if low_open else 'at least'} {low!r}")
    if high is not None and v > high:
        raise ValueError(f"{name}: {v!r} is above {high!r}")
    return v


def text(value, name):
    """``value`` as a non-empty str (an empty value is a mistake, never "the default")."""
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a string, got {type(value).__name__}")
    if value == "":
        raise ValueError(f"{name}: the value is empty")
    return value


_BYTES = _re.compile(r"^(\d+(?:\.\d+)?)\s*([kKmMgGtT]?)(i?[bB])?$")


def byte_count(limit, name="memory_limit"):
    """A memory limit as a positive number of bytes: an integer, or text such as ``"8G"``;
    None is 0 (the machine's available memory)."""
    if limit is None:
        return 0
    if isinstance(limit, str):
        match = _BYTES.match(limit.strip())
        if not match:
            raise ValueError(f"{name}: '{limit}' is not a size such as 8G or 512M")
        scale = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}[match.group(2).lower()]
        value = int(float(match.group(1)) * scale)
        if value <= 0:
            raise ValueError(f"{name}: '{limit}' is not positive")
        if value > _INT64_MAX:
            raise ValueError(f"{name}: '{limit}' does not fit in 64 bits")
        return value
    return integer(limit, name, low=1)
