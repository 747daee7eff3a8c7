"""Model descriptions as TOML files: the strict reader that turns one into a :class:`~.chain.ChainModel`.

A description names the robots (robot 1 in front) and the links between them; every field is a
:class:`~.parameters.Parameter`, written either as its default alone or as an inline table::

    description = "Three robots, both hinges 0.15 m behind the axles."
    [[robots]]                      # robot 1: the paper's robot (Section 4.1) where a field is left out
    m = 40.0                        # its mass m1 = 40 kg by default
    [[robots]]
    friction = 0.02                 # one viscous coefficient c2 for both wheels (friction_r, friction_l: one each)
    [[robots]]
    Im = { default = 12.0, name = "I3", description = "rear robot's inertia" }
    [[links]]                       # link 1 joins robot 2 to the hinge on robot 1
    d = 1.7
    e = 0.15                        # hinge offset: the hinge lies e behind P1 (optional; none: on the axle)
    [[links]]
    d = { default = 1.5, bound = "positive" }
    mass = 5.0                      # optional: a uniform rod, with inertia = ... about its middle

``robots = N`` (an integer) stands for N of the paper's robots; ``[[links]]`` left out means
the paper's link (d = 1.7 m, on the axle) between each pair.  A field's name, unit, bound and
description default to the paper's vocabulary (a2, b2, ..., d or d1, d2, ...); its unit is fixed
(the derivation works in SI units) and its bound must be one the field admits.

Reading is strict, with the scenarios' reader (:class:`linkedftc.scenarios.tables.Table`): every
mistake is one :class:`~linkedftc.errors.UsageError` line naming the file, the field and the fix
(``model my.toml: [[robots]][2] unknown key 'mass' (did you mean 'm'?); valid keys: ...``).  The
file must be a regular file of at most :data:`MAX_BYTES`, checked before it is read (a FIFO does
not block, ``/dev/zero`` is not read).  Chains the derivation cannot afford are refused here,
before any symbolic work (:data:`MAX_ROBOTS`).
"""

from __future__ import annotations

import os
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path

from linkedftc.errors import UsageError
from linkedftc.scenarios.tables import MISSING, Table, closest

from .chain import ChainModel, DescriptionError, Link, Robot
from .parameters import BOUNDS, Parameter

#: Every nonzero value's magnitude, in SI units: beyond it the numeric parts of the derivation (the
#: redundancy grid at the defaults, D(0) = prod d_i) under- or overflow.
SCALE = (1e-6, 1e6)
#: A description is a few hundred bytes; anything above this is not one.
MAX_BYTES = 256 * 1024
#: Longest chain derived: the structured route (derive.STRUCTURED_FROM robots on) takes about 4 min
#: for N = 10 on a 2-core machine (docs/choices.md, "The structured route"); longer chains are
#: refused before any work, with this reason.
MAX_ROBOTS = 10
TOO_LONG = (f"at most {MAX_ROBOTS} robots: longer chains are not derived (the structured derivation and the "
            "compiled step are measured up to 10 robots); describe a chain of at most 10")


@dataclass(frozen=True)
class FieldSpec:
    """What a field of a robot or a link is: its unit, the bounds it admits (the first is the
    usual one), its default (None: the value must be given) and its name and description,
    as templates in the robot or link index ``i`` (and, for links, the paper's N = 2 forms)."""

    unit: str
    bounds: tuple[str, ...]
    default: float | None
    name: str
    description: str
    paper_name: str = ""  # N = 2: the paper's unindexed name (d, e, m_L, I_L)
    paper_description: str = ""


_FRICTION = "N m s/rad"
ROBOT_FIELDS: dict[str, FieldSpec] = {
    "a": FieldSpec("m", ("nonnegative", "positive"), 0.3, "a{i}",
                   "Robot {i}: distance from the axle midpoint P{i} to the centre of mass C{i}"),
    "b": FieldSpec("m", ("positive",), 0.75, "b{i}", "Robot {i}: half the wheel track"),
    "r": FieldSpec("m", ("positive",), 0.15, "r{i}", "Robot {i}: wheel radius"),
    "m": FieldSpec("kg", ("positive",), 30.0, "m{i}", "Robot {i}: mass"),
    "Im": FieldSpec("kg m^2", ("positive",), 15.625, "Im{i}", "Robot {i}: moment of inertia about C{i}"),
    "friction": FieldSpec(_FRICTION, ("nonnegative", "positive"), 0.0, "c{i}",
                          "viscous friction coefficient of each wheel of Robot {i}"),
    "friction_r": FieldSpec(_FRICTION, ("nonnegative", "positive"), 0.0, "c_{i}r",
                            "viscous friction coefficient of wheel {i}r"),
    "friction_l": FieldSpec(_FRICTION, ("nonnegative", "positive"), 0.0, "c_{i}l",
                            "viscous friction coefficient of wheel {i}l"),
}
LINK_FIELDS: dict[str, FieldSpec] = {
    "d": FieldSpec("m", ("positive",), 1.7, "d{i}", "length of link {i}, from P{j} to the hinge on Robot {i}",
                   "d", "length of the link from the hinge P1 to P2"),
    "e": FieldSpec("m", ("real", "nonnegative", "positive"), None, "e{i}",
                   "hinge offset of link {i}: the hinge lies e{i} behind P{i}",
                   "e", "hinge offset: the hinge lies e behind P1"),
    "mass": FieldSpec("kg", ("nonnegative", "positive"), None, "m_L{i}", "mass of link {i}",
                      "m_L", "mass of the link"),
    "inertia": FieldSpec("kg m^2", ("nonnegative", "positive"), None, "I_L{i}",
                         "moment of inertia of link {i} about its middle",
                         "I_L", "moment of inertia of the link about its middle"),
}
#: What a user may write for a field, in words (for the suggestion of an unknown key).
ROBOT_WORDS = {"mass": "m", "inertia": "Im", "I": "Im", "radius": "r", "wheel_radius": "r", "track": "b",
               "half_track": "b", "com": "a", "offset": "a", "c": "friction", "damping": "friction"}
LINK_WORDS = {"length": "d", "offset": "e", "hinge_offset": "e", "m": "mass", "m_L": "mass", "I": "inertia",
              "I_L": "inertia", "Im": "inertia"}
WHAT = {"m": "the robot's mass", "Im": "its inertia about C_i", "r": "the wheel radius", "b": "half the track",
        "a": "the distance P_i C_i", "friction": "viscous wheel friction", "d": "the link's length",
        "e": "the hinge offset", "mass": "the link's mass", "inertia": "the link's inertia"}
PARAMETER_KEYS = ("default", "name", "unit", "bound", "description")
TOP_KEYS = ("name", "description", "robots", "links")
_EXAMPLE_ROBOTS = "[[robots]] tables, one per robot (robot 1 in front), or robots = 2"


def read_bytes_bounded(path: Path, what: str = "model") -> bytes:
    """The bytes of ``path`` if it is a regular file of at most MAX_BYTES; checked before reading
    (opened non-blocking, so a FIFO does not wait for a writer) and read to the bound only."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise UsageError(f"{what} {path}: no such file; give the path of a .toml model description") from None
    except IsADirectoryError:
        raise UsageError(f"{what} {path}: is a folder; give the path of a .toml model description") from None
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot open it ({exc.strerror}); check the path and its permissions") \
            from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise UsageError(f"{what} {path}: not a regular file (a device, FIFO or socket); "
                             "give the path of a .toml model description")
        if st.st_size > MAX_BYTES:
            raise UsageError(f"{what} {path}: {st.st_size} bytes, more than a model description's "
                             f"{MAX_BYTES} bytes; give the path of a .toml model description")
        chunks, size = [], 0
        while size <= MAX_BYTES:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_BYTES:
            raise UsageError(f"{what} {path}: grew past {MAX_BYTES} bytes while being read; give a fixed file")
        return b"".join(chunks)
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot read it ({exc.strerror})") from None
    finally:
        os.close(fd)


def load_description(path: str | Path, *, source: str | None = None) -> ChainModel:
    """The model a TOML description file describes (its name: ``name = ...``, else the file's stem)."""
    path = Path(path)
    source = source or str(path)
    raw = read_bytes_bounded(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"model {source}: not UTF-8 text (byte {exc.start}); save it as UTF-8 TOML") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"model {source}: not valid TOML ({exc}); fix the syntax there") from None
    return read_description(data, source, default_name=path.stem)


def read_description(data: object, source: str, *, default_name: str) -> ChainModel:
    """The model of one parsed description (``source`` names it in every message)."""
    top = Table(data, "", source, TOP_KEYS, kind="model")
    name = top.string("name", default_name, example='"my-chain"')
    description = top.string("description", "", example='"what this chain is"')
    robots = _robot_tables(top)
    n = len(robots)
    links = _link_tables(top, n)
    try:
        return ChainModel(name, description, robots=tuple(_robot(t, i) for i, t in enumerate(robots, 1)),
                          links=tuple(_link(t, i, n) for i, t in enumerate(links, 1)))
    except DescriptionError as exc:
        raise UsageError(f"model {source}: {_without_model_prefix(str(exc))}") from None


def _without_model_prefix(message: str) -> str:
    head, sep, rest = message.partition(": ")
    return rest if sep and head.startswith("model ") else message


def _robot_tables(top: Table) -> list[Table]:
    value = top.get("robots", example=_EXAMPLE_ROBOTS)
    if isinstance(value, bool) or not isinstance(value, (int, list)):
        raise top.fail("robots", f"must be {_EXAMPLE_ROBOTS}", value)
    if isinstance(value, int):
        if value < 1:
            raise top.fail("robots", "a chain needs at least one robot; e.g. robots = 2", value)
        if value > MAX_ROBOTS:
            raise top.fail("robots", TOO_LONG, value)
        value = [{}] * value
    if not value:
        raise top.fail("robots", f"is empty; a chain needs at least one robot: add {_EXAMPLE_ROBOTS}", value)
    if len(value) > MAX_ROBOTS:
        raise top.fail("robots", f"{len(value)} robots; {TOO_LONG}")
    return [_expect(top.child(t, f"[[robots]][{i}]"), ROBOT_FIELDS, ROBOT_WORDS) for i, t in enumerate(value, 1)]


def _link_tables(top: Table, n: int) -> list[Table]:
    if "links" not in top.data:
        return [top.child({}, f"[[links]][{i}]") for i in range(1, n)]
    value = top.data["links"]
    if not isinstance(value, list):
        raise top.fail("links", "must be [[links]] tables, one per link (link i joins robot i+1 to robot i)", value)
    if len(value) != n - 1:
        fix = "remove [[links]]" if n == 1 else f"give {n - 1} [[links]] tables (link i joins robot i+1 to robot i)"
        raise top.fail_whole(f"{n} robot{'s' * (n != 1)} need {n - 1} link{'s' * (n != 2)}, got {len(value)} "
                             f"[[links]]; {fix}")
    return [_expect(top.child(t, f"[[links]][{i}]"), LINK_FIELDS, LINK_WORDS) for i, t in enumerate(value, 1)]


def _expect(t: Table, fields: dict, words: dict[str, str]) -> Table:
    """Refuse an unknown key, suggesting the field it probably meant: the closest field name, or the
    field a word for it names (``mass`` -> ``m``, ``lenght`` -> ``length`` -> ``d``)."""
    for key in t.data:
        if key in fields:
            continue
        match = closest(str(key), [*fields, *words])
        field = words.get(match, match) if match is not None else None
        hint = f" (did you mean '{field}', {WHAT[field]}?)" if field in WHAT else f" (did you mean '{field}'?)"
        raise UsageError(f"{t.origin}: {t.where} unknown key '{key}'{hint if field else ''}; "
                         f"valid keys: {', '.join(fields)}")
    return t


def _robot(t: Table, i: int) -> Robot:
    fields = {k: _parameter(t, k, ROBOT_FIELDS[k], i) for k in ("a", "b", "r", "m", "Im")}
    if "friction" in t.data and ("friction_r" in t.data or "friction_l" in t.data):
        raise t.fail_whole("give friction (both wheels) or friction_r / friction_l (one each), not both")
    if "friction" in t.data:
        c = _parameter(t, "friction", ROBOT_FIELDS["friction"], i)
        friction = (c, c)
    else:
        friction = tuple(_parameter(t, k, ROBOT_FIELDS[k], i) if k in t.data else None
                         for k in ("friction_r", "friction_l"))
    return Robot(**fields, friction=friction)


def _link(t: Table, i: int, n: int) -> Link:
    fields = {k: _parameter(t, k, LINK_FIELDS[k], i, paper=n == 2) for k in LINK_FIELDS
              if k == "d" or k in t.data}
    return Link(**fields)


def field_names(spec: FieldSpec, i: int, paper: bool = False) -> tuple[str, str]:
    """(name, description) of the field ``spec`` of robot or link ``i`` (``paper``: a link of a
    two-robot chain, with the paper's unindexed names)."""
    name = spec.paper_name if paper and spec.paper_name else spec.name
    description = spec.paper_description if paper and spec.paper_description else spec.description
    return name.format(i=i, j=i + 1), description.format(i=i, j=i + 1)


def field_parameter(spec: FieldSpec, i: int, default: float, paper: bool = False) -> Parameter:
    """The field's Parameter with its usual name, unit, bound and description, and ``default``."""
    name, description = field_names(spec, i, paper)
    return Parameter(name, spec.unit, default, spec.bounds[0], description)  # type: ignore[arg-type]


def _parameter(t: Table, key: str, spec: FieldSpec, i: int, paper: bool = False) -> Parameter:
    """The Parameter of field ``key``: a number (its default) or {default, name, unit, bound, description}."""
    name, description = field_names(spec, i, paper)
    value = t.data.get(key)
    bound = spec.bounds[0]
    fallback = spec.default if spec.default is not None else MISSING
    example = spec.default if spec.default is not None else 0.1
    if isinstance(value, dict):
        sub = t.child(value, f"{t.where} {key}", PARAMETER_KEYS)
        value = sub.number("default", fallback, example=example, unit=spec.unit)
        name = sub.string("name", name, example=f'"{name}"')
        if not name.isidentifier():
            raise sub.fail("name", "must be an identifier (letters, digits and _, not starting with a digit); "
                                   f"e.g. name = \"{spec.name.format(i=i, j=i + 1)}\"", name)
        unit = sub.string("unit", spec.unit, example=f'"{spec.unit}"')
        if unit != spec.unit:
            raise sub.fail("unit", f"{key} is in {spec.unit} (the derivation works in SI units); "
                                   f"write unit = \"{spec.unit}\" or leave it out", unit)
        bound = sub.string("bound", bound, example=f'"{bound}"')
        if bound not in spec.bounds:
            raise sub.fail("bound", f"a {key} admits bound {' or '.join(repr(b) for b in spec.bounds)}", bound)
        description = sub.string("description", description)
        where, field = sub, "default"
    else:
        where, field = t, key
        value = t.number(key, fallback, example=example, unit=spec.unit)
    holds = BOUNDS[bound][1]
    if value != 0 and not SCALE[0] <= abs(value) <= SCALE[1]:
        raise where.fail(field, f"|{field}| must lie in [{SCALE[0]:g}, {SCALE[1]:g}] {spec.unit} (or be 0 where its "
                                "bound allows), the scale the numeric analyses are conditioned for; "
                                f"e.g. {field} = {example}", where.data.get(field, value))
    if not holds(value):
        rule = {"positive": "> 0", "nonnegative": ">= 0"}[bound]
        example = spec.default if spec.default is not None and holds(spec.default) else 0.1
        raise where.fail(field, f"must be {rule} ({bound} {spec.unit}); e.g. {field} = {example}",
                         where.data.get(field, value))
    return Parameter(name, spec.unit, float(value), bound, description)  # type: ignore[arg-type]
