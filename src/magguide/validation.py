"""Input validation shared by every entry point: one base model, one one-line error format.

Parameters (:mod:`magguide.params`), scenarios (:mod:`magguide.sim.scenarios`) and sweep
specifications (:mod:`magguide.sweep.spec`) are pydantic models derived from
:class:`FrozenModel`: frozen, unknown keys refused, every float finite (NaN and ±inf are
refused unless a field documents infinity) and booleans refused where a number is expected
(``mass = true`` is not 1 kg). A :class:`pydantic.ValidationError` becomes one line by
:func:`one_line`: the dotted field path, the value (echo capped at :data:`ECHO_LIMIT`
characters), what is wrong and the field's description with its unit and range.

The rest guards the edges the models cannot see: files that cannot be read
(:func:`read_text`, :func:`read_toml`), argument types of the Python API
(:func:`check_type`, :func:`check_number`), points that must lie on the car
(:func:`check_car_point`), the memory a run would need (:func:`check_memory`) and the
permissions of output folders (:func:`apply_umask`).

Examples
--------
>>> from magguide.params import load_params, params_from_dict
>>> params_from_dict({"car": {"mass": float("nan")}})
Traceback (most recent call last):
...
magguide.errors.ConfigError: car.mass = nan: Input should be a finite number — empty car mass [kg]
>>> params_from_dict({"car": {"mass": True}})
Traceback (most recent call last):
...
magguide.errors.ConfigError: car.mass = True: must be a number, not a boolean — empty car mass [kg]
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import re
import time
import tomllib
import types
import typing
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator
from pydantic.dataclasses import dataclass as pydantic_dataclass
from pydantic.fields import FieldInfo

from .errors import ArgumentTypeError, ConfigError, MagGuideWarning

ECHO_LIMIT = 60
"""Longest echo of an input value in an error message [characters]."""


# -- the base model ------------------------------------------------------------------------


class FrozenModel(BaseModel):
    """Base of every input model: frozen, no unknown keys, finite floats, no bool numbers."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", validate_default=True, allow_inf_nan=False
    )

    @field_validator("*", mode="before")
    @classmethod
    def _plain_values(cls, value: Any, info) -> Any:
        if isinstance(value, bool | list | tuple | str):  # numbers and tables pass at once
            check_plain(value, _annotation(cls, info.field_name))
        elif isinstance(value, int | float) and _is_flag_field(cls, info.field_name):
            # pydantic would read 1 and 0.0 as booleans
            raise ValueError("must be true or false (a TOML boolean), not a number")
        return value


@functools.cache
def _annotation(cls: type, name: str | None) -> Any:
    field = cls.model_fields.get(name) if name else None
    return field.annotation if field is not None else Any


@functools.cache
def _is_flag_field(cls: type, name: str | None) -> bool:
    return is_flag(_annotation(cls, name))


MAX_ITEMS = 100_000
"""Most values a list of an input may hold (a longer one is refused at once, before the
element-wise validation that would take seconds)."""


def check_plain(value: Any, annotation: Any) -> None:
    """Refuse lists longer than :data:`MAX_ITEMS` and booleans where numbers belong.

    Raises
    ------
    ValueError
        With the message the one-line formatter shows after the field.
    """
    if isinstance(value, str):
        if is_flag(annotation):  # pydantic would read "no", "off", "0" … as false
            raise ValueError("must be true or false (a TOML boolean), not a string")
        if is_number(annotation):  # pydantic would read "900" as 900
            raise ValueError("must be a number, not a string")
        return
    if isinstance(value, list | tuple) and len(value) > MAX_ITEMS:
        raise ValueError(f"too many values ({len(value)}; at most {MAX_ITEMS})")
    if not accepts_bool(annotation) and contains_bool(value):
        raise ValueError("must be a number, not a boolean")


@functools.cache
def _sole_type(annotation: Any) -> Any:
    """``X`` for an annotation ``X`` or ``X | None``; None for a wider union."""
    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return annotation  # list[float] stays a list
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return args[0] if len(args) == 1 else None


def is_number(annotation: Any) -> bool:
    """Whether a field holds one number and nothing else but None (``float``, ``int | None``)."""
    return _sole_type(annotation) in (float, int)


def is_flag(annotation: Any) -> bool:
    """Whether a field holds a boolean and nothing else but None (``bool``, ``bool | None``)."""
    return _sole_type(annotation) is bool


@functools.cache
def accepts_bool(annotation: Any) -> bool:
    """Whether a field may hold a boolean anywhere in its value: its annotation names
    ``bool``, a ``Literal`` of one, ``Any``, or a model (which checks its own fields)."""
    if annotation is bool or annotation is Any or annotation is object:
        return True
    if isinstance(annotation, type) and _fields(annotation) is not None:
        return True
    if typing.get_origin(annotation) is typing.Literal:
        return any(isinstance(a, bool) for a in typing.get_args(annotation))
    return any(accepts_bool(a) for a in typing.get_args(annotation))


def contains_bool(value: Any) -> bool:
    """Whether ``value`` is a bool or a list, tuple or dict holding one (at any depth)."""
    if isinstance(value, bool):
        return True
    if isinstance(value, list | tuple):
        return any(contains_bool(v) for v in value)
    if isinstance(value, dict):
        return any(contains_bool(v) for v in value.values())
    return False


# -- one line per error ------------------------------------------------------------------------

_TAG = re.compile(r"[\[\]()]|^function-|^(float|int|str|bool|list|tuple|dict|none|literal)$", re.I)


def echo(value: Any, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)`` capped at ``limit`` characters (long sequences show their length).

    Examples
    --------
    >>> echo(list(range(10**6)))
    '[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, … (1000000 items)]'
    >>> echo(1.5)
    '1.5'
    """
    if isinstance(value, tuple):
        value = list(value)
    text = repr(value)
    if len(text) <= limit:
        return text
    if isinstance(value, list | dict):
        items = list(value.items() if isinstance(value, dict) else value)
        head = repr(type(value)(items[:10]) if isinstance(value, dict) else items[:10])
        head = head[: limit - 1].rstrip(",}] ") if len(head) > limit else head[:-1]
        close = "}" if isinstance(value, dict) else "]"
        return f"{head}, … ({len(items)} items){close}"
    return text[: limit - 1] + "…"


def _path(parts: Sequence[Any]) -> str:
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            key = f'"{p}"' if "." in str(p) else str(p)
            out += f".{key}" if out else key
    return out


def _fields(t: Any) -> dict[str, FieldInfo] | None:
    """Fields of a pydantic model or pydantic dataclass (None for other types)."""
    if isinstance(t, type) and issubclass(t, BaseModel):
        return t.model_fields
    return getattr(t, "__pydantic_fields__", None) if isinstance(t, type) else None


def _models_in(annotation: Any) -> list[type]:
    """The models and input dataclasses inside a type annotation (unions, tuples, dicts)."""
    found: list[type] = []

    def visit(t: Any) -> None:
        if _fields(t) is not None:
            found.append(t)
        for a in typing.get_args(t):
            visit(a)

    visit(annotation)
    return found


def _model_names(root: type) -> set[str]:
    seen: set[str] = set()

    def visit(t: type) -> None:
        if t.__name__ in seen:
            return
        seen.add(t.__name__)
        for f in (_fields(t) or {}).values():
            for m in _models_in(f.annotation):
                visit(m)

    visit(root)
    return seen


def _user_parts(loc: Sequence[Any], root: type) -> list[Any]:
    """The location without pydantic's union and validator tags."""
    names = _model_names(root)
    return [p for p in loc if isinstance(p, int) or not (_TAG.search(str(p)) or p in names)]


def field_at(root: type, parts: Sequence[Any]) -> FieldInfo | None:
    """The deepest model field on a user path (dict keys and indexes are stepped over)."""
    models: list[type] = [root]
    found: FieldInfo | None = None
    for part in parts:
        if isinstance(part, int):
            continue
        nxt: list[type] = []
        for m in models:
            info = (_fields(m) or {}).get(str(part))
            if info is not None:
                found = info
                nxt += _models_in(info.annotation)
        models = nxt or models
    return found


def _allowed(root: type, parents: Sequence[Any]) -> str:
    info = field_at(root, parents) if parents else None
    models = (_models_in(info.annotation) if info is not None else []) or [root]
    names: list[str] = []
    for m in models:
        names += [n for n in (_fields(m) or {}) if n not in names]
    return ", ".join(names)


def _head(err: dict) -> tuple:
    loc = err["loc"]
    k = next(
        (i for i, p in enumerate(loc) if not isinstance(p, int) and _TAG.search(str(p))), len(loc)
    )
    return tuple(loc[:k])


def _pick(errors: list[dict]) -> dict:
    """The error to report: the first field's; of a union's branches, the one with the
    fewest errors (the branch the input came closest to), its deepest error."""
    head = _head(errors[0])
    same = [e for e in errors if _head(e) == head]
    branches: dict[Any, list[dict]] = {}
    for e in same:
        branches.setdefault(e["loc"][len(head)] if len(e["loc"]) > len(head) else None, []).append(
            e
        )
    best = min(branches.values(), key=len)
    return max(best, key=lambda e: len(e["loc"]))


def one_line(exc: ValidationError, root: type, prefix: str = "", table: str = "") -> str:
    """One line for a validation error of model ``root``: path, value, problem, unit.

    Parameters
    ----------
    exc : pydantic.ValidationError
    root : type
        The pydantic model or input dataclass validated (its fields give the descriptions
        and the allowed keys).
    prefix : str
        Where the input comes from (a file, a table entry), written as ``"{prefix}: "``.
    table : str
        Name of the root table in messages about unknown keys (``"sweep"`` gives
        ``[sweep.controller]``); without it the first path part is the table (``[car]``).

    Returns
    -------
    str
        ``"{path} = {value}: {problem} — {description}"``, the value echo capped at
        :data:`ECHO_LIMIT` characters.
    """
    err = _pick(exc.errors())
    parts = _user_parts(err["loc"], root)
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    kind = err["type"]
    lead = f"{prefix}: " if prefix else ""
    if kind == "extra_forbidden":
        inner = _path(parts[:-1])
        section = ".".join(x for x in (table, inner) if x)
        section = f"[{section}]" if section else "top level"
        allowed = _allowed(root, parts[:-1])
        return f"{lead}unknown key '{_path(parts)}' (allowed in {section}: {allowed})"
    if not parts or msg.startswith(tuple(f"{parts[0]}{c}" for c in ':."[ ')):
        return f"{lead}{msg}"  # a model's own check names its fields
    info = field_at(root, parts)
    unit = f" — {info.description}" if info is not None and info.description else ""
    value = err.get("input")
    if kind == "missing" and isinstance(parts[-1], int):
        msg = f"too few values (value {parts[-1] + 1} is missing)"
        parts = parts[:-1]
    elif kind == "missing":
        value = None
    shown = f" = {echo(value)}" if value is not None and not isinstance(value, dict) else ""
    return f"{lead}{_path(parts)}{shown}: {msg}{unit}"


def validate_model(model: type[BaseModel], data: Any, prefix: str = "", table: str = "") -> Any:
    """``model.model_validate(data)`` with one-line :class:`ConfigError` s.

    Raises
    ------
    ConfigError
        One line naming the field (see :func:`one_line`).
    """
    if not isinstance(data, Mapping):
        where = f"{prefix}: " if prefix else ""
        raise ConfigError(f"{where}must be a table of keys, got {echo(data)}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise ConfigError(one_line(exc, model, prefix, table)) from None


# -- input dataclasses ---------------------------------------------------------------------------

INPUT_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False, arbitrary_types_allowed=True)
"""Configuration of the input dataclasses (as :class:`FrozenModel`)."""


def input_dataclass(cls: type) -> type:
    """A frozen pydantic dataclass validated like :class:`FrozenModel`, with one-line errors.

    It stays a dataclass (positional construction, :func:`dataclasses.replace`, which
    validates again); a bad value raises :class:`~magguide.errors.ConfigError` naming the
    field, prefixed by ``cls._where(values)`` when the class defines it.
    """
    dc = pydantic_dataclass(cls, config=INPUT_CONFIG, frozen=True)
    names = tuple(f.name for f in dataclasses.fields(dc))
    raw_init = dc.__init__

    @functools.wraps(raw_init)
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if len(args) > len(names):
            raise ArgumentTypeError(f"{dc.__name__}: at most {len(names)} positional arguments")
        for name, value in zip(names, args, strict=False):
            if name in kwargs:
                raise ArgumentTypeError(f"{dc.__name__}: {name} given twice")
            kwargs[name] = value
        where = getattr(dc, "_where", None)
        _construct(dc, raw_init, self, kwargs, where(kwargs) if where else "")

    dc.__init__ = __init__
    dc.__raw_init__ = raw_init
    return dc


def build(dc: type, data: Any, prefix: str = "") -> Any:
    """An instance of input dataclass ``dc`` from a mapping, errors prefixed by ``prefix``.

    Raises
    ------
    ConfigError
        One line naming the field.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix + ': ' if prefix else ''}must be a table, got {echo(data)}")
    self = object.__new__(dc)
    _construct(dc, dc.__raw_init__, self, dict(data), prefix)
    return self


def _construct(dc: type, raw_init, self: Any, kwargs: dict[str, Any], prefix: str) -> None:
    fields = _fields(dc) or {}
    lead = f"{prefix}: " if prefix else ""
    for name, value in kwargs.items():
        info = fields.get(name)
        if info is None:
            allowed = ", ".join(fields)
            raise ConfigError(f"{lead}unknown key '{name}' (allowed: {allowed})")
        try:
            check_plain(value, info.annotation)
        except ValueError as exc:
            unit = f" — {info.description}" if info.description else ""
            raise ConfigError(f"{lead}{name} = {echo(value)}: {exc}{unit}") from None
    try:
        raw_init(self, **kwargs)
    except ValidationError as exc:
        raise ConfigError(one_line(exc, dc, prefix)) from None


# -- files ---------------------------------------------------------------------------------------


MAX_FILE_BYTES = 64 << 20
"""Largest input file read (configuration, scenario, sweep spec, force table) [bytes]."""


def check_writable_parent(path: str | Path, flag: str) -> None:
    """Refuse a path whose nearest existing ancestor is a file or cannot be written into
    (one :class:`ConfigError` line starting with ``flag``), before any work is done."""
    ancestor = Path(os.path.abspath(path)).parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"{flag} {path}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {path}: cannot write into {ancestor} (permission denied)")


def read_bytes(path: str | Path, what: str = "file") -> bytes:
    """The bytes of a file; every reason it cannot be read is one :class:`ConfigError` line.

    Raises
    ------
    ConfigError
        Not found, a folder, no permission, or another I/O error.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:  # bounded: /dev/zero or a runaway pipe never ends
            data = fh.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ConfigError(f"{p}: {what} larger than {MAX_FILE_BYTES >> 20} MiB (not an input)")
        return data
    except FileNotFoundError:
        raise ConfigError(f"{p}: {what} not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a folder, not a {what}") from None
    except PermissionError:
        raise ConfigError(f"{p}: {what} cannot be read (permission denied)") from None
    except OSError as exc:
        raise ConfigError(f"{p}: {what} cannot be read ({exc.strerror or exc})") from None


def read_text(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of a file (see :func:`read_bytes`); binary or Latin-1 files are refused.
    A leading byte-order mark (as some Windows editors write) is dropped.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     read_text(d, "force table")
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: ...: is a folder, not a force table
    """
    data = read_bytes(path, what)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not a UTF-8 text {what} (byte {exc.start + 1} is 0x{data[exc.start]:02x}; "
            "binary file or another encoding?)"
        ) from None


def read_csv_text(path: Path, error: type[Exception], what: str | None = None) -> str:
    """The text of a CSV file; a missing or unreadable one is one ``error`` line:
    ``<path>: <what> not found`` or ``<path>: cannot read <what>: <reason>`` (``what``
    default: ``file`` and nothing).

    Raises
    ------
    error
        The file is missing, cannot be read or is not text.

    Examples
    --------
    >>> read_csv_text(Path("nowhere.csv"), ConfigError, "rail profile file")
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: nowhere.csv: rail profile file not found
    """
    try:
        with Path(path).open() as fh:  # bounded, as read_bytes
            text = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise error(f"{path}: {what or 'file'} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read{' ' + what if what else ''}: {exc}") from None
    if len(text) > MAX_FILE_BYTES:
        raise error(
            f"{path}: {what or 'file'} larger than {MAX_FILE_BYTES >> 20} MiB (not an input)"
        )
    return text


def read_toml(path: str | Path, what: str = "configuration file") -> dict[str, Any]:
    """Read a TOML file; I/O, encoding and syntax errors become one :class:`ConfigError` line.

    Examples
    --------
    >>> read_toml("/nonexistent/x.toml")
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: /nonexistent/x.toml: configuration file not found
    """
    p = check_path(path, "path")
    text = read_text(p, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


def check_path(value: Any, name: str) -> Path:
    """``value`` as a non-empty :class:`~pathlib.Path` (str or path-like).

    Raises
    ------
    ArgumentTypeError
        If it is neither.
    """
    if isinstance(value, str | os.PathLike) and str(value).strip():
        return Path(value)
    raise ArgumentTypeError(f"{name} = {echo(value)}: must be a file path (str or Path)")


# -- arguments of the Python API -----------------------------------------------------------


def check_type(value: Any, types_: type | tuple[type, ...], name: str, expected: str) -> Any:
    """Return ``value`` if it is an instance of ``types_``, else raise one line.

    Raises
    ------
    ArgumentTypeError
        ``"{name} = {value}: must be {expected}, got {type}"`` (a ConfigError and a TypeError).

    Examples
    --------
    >>> check_type("x", int, "workers", "an integer")
    Traceback (most recent call last):
    ...
    magguide.errors.ArgumentTypeError: workers = 'x': must be an integer, got str
    """
    if isinstance(value, types_) and not (
        isinstance(value, bool) and bool not in _as_tuple(types_)
    ):
        return value
    raise ArgumentTypeError(
        f"{name} = {echo(value)}: must be {expected}, got {type(value).__name__}"
    )


def _as_tuple(t: type | tuple[type, ...]) -> tuple[type, ...]:
    return t if isinstance(t, tuple) else (t,)


def check_number(
    value: Any,
    name: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    unit: str = "",
) -> float:
    """``value`` as a finite float within the bounds (bools and strings refused).

    Raises
    ------
    ArgumentTypeError
        Not a number.
    ConfigError
        Not finite or out of bounds.

    Examples
    --------
    >>> check_number(float("inf"), "--duration", gt=0, unit="s")
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: --duration = inf: must be a finite number > 0 s
    """
    check_type(value, numbers.Real, name, "a number")
    v = float(value)
    bounds = [f"> {gt:g}" if gt is not None else "", f">= {ge:g}" if ge is not None else ""]
    bounds += [f"<= {le:g}" if le is not None else ""]
    text = " and ".join(b for b in bounds if b)
    rule = f"must be a finite number{' ' + text if text else ''}{' ' + unit if unit else ''}"
    ok = math.isfinite(v)
    ok = ok and (gt is None or v > gt) and (ge is None or v >= ge) and (le is None or v <= le)
    if not ok:
        raise ConfigError(f"{name} = {echo(value)}: {rule}")
    return v


def check_choice(value: Any, name: str, allowed: Sequence[str]) -> None:
    """Refuse a value outside its fixed choices with one :class:`ConfigError` line.

    Raises
    ------
    ConfigError
        ``value`` is not one of ``allowed``.

    Examples
    --------
    >>> check_choice("oracle", "--observer", ("kalman", "luenberger"))
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: --observer 'oracle': must be one of kalman, luenberger
    """
    if value not in allowed:
        raise ConfigError(f"{name} {value!r}: must be one of {', '.join(allowed)}")


# -- points on the car ---------------------------------------------------------------------------


def car_box(geometry: Any) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """The car's bounding box relative to O [m]: x over the car width, y over the depth or
    the rails, z from the lower guide packages or the floor to the upper packages."""
    g = geometry
    hx = 0.5 * g.car_width
    hy = max(0.5 * g.car_depth, g.rail_half_span)
    h = g.package_half_height
    return (-hx, hx), (-hy, hy), (min(-h, g.floor_height), max(h, g.floor_height))


def check_car_point(point: Sequence[float], geometry: Any, name: str, floor: bool = False):
    """Refuse a point outside the car (or, with ``floor``, an (x, y) off the floor).

    Raises
    ------
    ConfigError
        Naming the point, the box and the parameters it comes from.

    Examples
    --------
    >>> from magguide.params import GeometryParams
    >>> check_car_point((5.0, 0.0, 0.0), GeometryParams(), "force.point")
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: force.point = [5.0, 0.0, 0.0]: outside the car: x in [-0.7, 0.7], y in [-0.65, 0.65], z in [-1.4, 1.4] m (car_width, car_depth, rail_half_span, package_half_height of [geometry])
    """
    if floor:
        hx, hy = 0.5 * geometry.car_width, 0.5 * geometry.car_depth
        box = ((-hx, hx), (-hy, hy))
        what = "off the floor"
        source = "car_width/2, car_depth/2 of [geometry]"
    else:
        box = car_box(geometry)
        what = "outside the car"
        source = "car_width, car_depth, rail_half_span, package_half_height of [geometry]"
    tol = 1e-9
    inside = all(lo - tol <= float(v) <= hi + tol for v, (lo, hi) in zip(point, box, strict=False))
    if not inside:
        ranges = ", ".join(
            f"{axis} in [{lo:.4g}, {hi:.4g}]" for axis, (lo, hi) in zip("xyz", box, strict=False)
        )
        raise ConfigError(f"{name} = {echo(list(point))}: {what}: {ranges} m ({source})")


# -- memory of a run -------------------------------------------------------------------------------

RESULT_COPIES = 3
"""Copies of the output rows a run holds at its peak: the engine's rows, the results'
arrays and their derived quantities. Measured with tracemalloc on wall-impact over 30 s
(60 001 rows of 97 values): 1.26 copies for the run and its metrics, 2.27 with the CSV
export of ``--out``; 3 leaves room for the figures."""

MEMORY_FRACTION = 0.5
"""Share of the available memory a run may take."""


def available_memory() -> int:
    """Memory available to a new allocation [bytes] (``MemAvailable`` on Linux)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    try:  # pragma: no cover - not Linux
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 1 << 62


def available_cores() -> int:
    """Processor cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def rows_memory(n_rows: int, n_columns: int, copies: int = RESULT_COPIES) -> int:
    """Bytes a run keeping ``n_rows`` output rows of ``n_columns`` floats needs at its peak.

    Examples
    --------
    >>> rows_memory(2001, 97)  # wall-impact: 1 s at 2 kHz, 97 values per row
    4658328
    """
    return int(n_rows) * int(n_columns) * 8 * int(copies)


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units.

    Examples
    --------
    >>> format_bytes(1.55e15)
    '1.38 PiB'
    """
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def check_memory(nbytes: int, what: str, advice: str) -> None:
    """Refuse a request that needs more than :data:`MEMORY_FRACTION` of the available memory.

    Parameters
    ----------
    nbytes : int
        Estimated peak memory [bytes], e.g. from :func:`rows_memory`.
    what : str
        What is asked for ("1e+09 s at 2000 output rows per second").
    advice : str
        How to ask for less.

    Raises
    ------
    ConfigError
        One line with the estimate, the memory available and the advice.
    """
    now = time.monotonic()
    source, when, recent = _RECENT_MEMORY
    if source is available_memory and now - when < RECENT_MEMORY_AGE:
        if nbytes <= SMALL_REQUEST * recent:
            return  # far below the limit of a reading a moment ago
    available = available_memory()
    _RECENT_MEMORY[:] = [available_memory, now, available]
    limit = MEMORY_FRACTION * available
    if nbytes > limit:
        raise ConfigError(
            f"{what} would need about {format_bytes(nbytes)} of memory, "
            f"{format_bytes(available_memory())} is available: {advice}"
        )


RECENT_MEMORY_AGE = 1.0
"""Seconds a reading of the available memory stands for requests far below it."""

SMALL_REQUEST = 0.01
"""Share of a recent reading below which :func:`check_memory` does not read the memory again:
a sweep's cases check their few MB each (measured: 0.12 ms per case reading
``/proc/meminfo``); a refusal always comes from a fresh reading."""

_RECENT_MEMORY: list[Any] = [None, -math.inf, 0]
"""[the function read, time.monotonic() of the reading, bytes available then]."""


def check_run_memory(
    n_rows: int,
    n_columns: int,
    what: str,
    advice: str = "shorten the duration or lower the output rate (--output-rate, "
    "simulation.output_rate)",
    copies: int = RESULT_COPIES,
) -> None:
    """Refuse a run whose kept output rows would not fit in memory (:func:`check_memory`).

    Written in the number of rows the run keeps, so that any output decimation is
    accounted for by the caller's row count.

    Raises
    ------
    ConfigError
        ``"{what} keeping N output rows would need about X of memory, Y is available: …"``.

    Examples
    --------
    >>> check_run_memory(2 * 10**12, 97, "simulating 1e9 s")
    Traceback (most recent call last):
    ...
    magguide.errors.ConfigError: simulating 1e9 s keeping 2e+12 output rows would need about 4.14 PiB of memory, ... is available: shorten the duration or lower the output rate (--output-rate, simulation.output_rate)
    """
    check_memory(
        rows_memory(n_rows, n_columns, copies), f"{what} keeping {n_rows:.4g} output rows", advice
    )


STEP_COST = 0.9e-6
"""Cost of one integration step of the 12-magnet engine on one core [s], a round estimate:
on the 2-core development machine the digital wall impact takes 0.5–0.6 µs a step, the
continuous 0.7–0.8 µs, a comfort run about 1 µs with its inputs (README "Speed")."""

LONG_RUN = 600.0
"""Estimated computing time [s] above which a run warns before it starts."""


def warn_long_run(n_steps: int, what: str, step_cost: float = STEP_COST) -> float:
    """Estimate a run's computing time from its step count; warn if it exceeds
    :data:`LONG_RUN` (the run goes ahead). Returns the estimate [s].

    Examples
    --------
    >>> round(warn_long_run(10_000, "a short run"), 4)
    0.009
    """
    estimate = float(n_steps) * step_cost
    if estimate > LONG_RUN:
        warn(
            f"{what} takes {n_steps:.3g} integration steps, about {estimate / 3600:.2g} h "
            "of computing at ~1 µs per step"
        )
    return estimate


# -- output folders and warnings --------------------------------------------------------------


def current_umask() -> int:
    """The process's file-mode creation mask (read without changing it where possible)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:  # pragma: no cover - not Linux
        pass
    mask = os.umask(0o022)  # pragma: no cover
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


def apply_umask(path: str | Path, mode: int = 0o777) -> None:
    """Give a folder made by :func:`tempfile.mkdtemp` (mode 0700) the umask's permissions."""
    os.chmod(path, mode & ~current_umask())


def warn(message: str) -> None:
    """Issue a :class:`~magguide.errors.MagGuideWarning` (the CLI prints it as one line)."""
    warnings.warn(message, MagGuideWarning, stacklevel=3)


__all__ = [
    "ECHO_LIMIT",
    "MAX_ITEMS",
    "FrozenModel",
    "accepts_bool",
    "apply_umask",
    "available_memory",
    "build",
    "car_box",
    "check_car_point",
    "check_memory",
    "check_number",
    "check_path",
    "check_plain",
    "check_writable_parent",
    "check_run_memory",
    "check_type",
    "contains_bool",
    "current_umask",
    "echo",
    "field_at",
    "format_bytes",
    "input_dataclass",
    "one_line",
    "read_bytes",
    "read_text",
    "read_toml",
    "rows_memory",
    "validate_model",
    "warn",
    "warn_long_run",
]
