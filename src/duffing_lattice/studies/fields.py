"""Building blocks of the study configs: typed fields, the frozen base model and the translation
of pydantic's errors into one :class:`~duffing_lattice.errors.ParameterError`.

Every study config is a frozen pydantic model (``extra="forbid"``, finite floats unless a field
says otherwise). Scalars are strict (``"10"`` is not an integer, ``true`` is not a number); lists
from TOML are accepted for tuple fields, so a config reads the same from a file, from ``--set``
and from Python. Cross-field rules are model validators that raise ``ParameterError`` with the
field they concern; :meth:`StudyConfig.build` reports every problem at once.
"""

from __future__ import annotations

import json
import re
from collections.abc import Hashable, Mapping, Sequence
from types import MappingProxyType
from typing import Annotated, Any, ClassVar, Literal, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict, ValidationError

from ..errors import ParameterError
from ..params import close_match

Int = Annotated[int, Strict()]
Float = Annotated[float, Strict()]
Str = Annotated[str, Strict()]
#: The largest count (``PosInt``) a study setting may ask for (samples, grid points, periods, ...): a store of
#: more than this many entries along one axis would not fit in memory (``samples = 1e10`` is
#: refused here, before anything is allocated; the CLI also bounds the whole store's bytes).
MAX_COUNT = 10_000_000
PosInt = Annotated[int, Strict(), Field(ge=1, le=MAX_COUNT)]
NonNegInt = Annotated[int, Strict(), Field(ge=0)]      # seeds too: not capped
Positive = Annotated[float, Strict(), Field(gt=0)]
NonNegative = Annotated[float, Strict(), Field(ge=0)]

#: Enumerations. Each equals a tuple of the layer that owns the vocabulary (a test checks it):
#: regimes of the paper, amplitude models and ``defaults.TERMS``, ``solvers.run.BACKENDS``,
#: ``solvers.reference.METHODS``.
Regime = Literal["hardening", "softening"]
AmplitudeModel = Literal["order1", "order2"]
Terms = Literal["derived", "paper"]
Backend = Literal["fast", "scipy"]
Method = Literal["DOP853", "RK45", "LSODA", "Radau", "BDF"]

H = TypeVar("H", bound=Hashable)


def _unique(values: Sequence[H]) -> Sequence[H]:
    seen: set[Hashable] = set()
    dup = [v for v in values if v in seen or seen.add(v)]  # type: ignore[func-returns-value]
    if dup:
        raise ValueError(f"has duplicate entries {sorted(set(dup), key=str)}: each value is one coordinate")
    return values


def _increasing(pair: tuple[float, float]) -> tuple[float, float]:
    lo, hi = pair
    if not lo < hi:
        raise ValueError(f"must be [low, high] with low < high, got {[lo, hi]}")
    return pair


#: Metadata of a list whose values become coordinates: at least one, no repeats.
NonEmpty = Field(min_length=1)
Distinct = AfterValidator(_unique)

Regimes = Annotated[tuple[Regime, ...], NonEmpty, Distinct]
ThetaRange = Annotated[tuple[Positive, Positive], AfterValidator(_increasing)]


class StudyConfig(BaseModel):
    """Base of every study config: frozen, no unknown keys, finite floats.

    Class attributes: ``QUICK``, the settings of ``--quick`` (applied over the defaults, under
    the user's overrides).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    QUICK: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    @classmethod
    def build(cls: type[C], overrides: Mapping[str, Any] | None = None, *, quick: bool = False,
              study: str = "") -> C:
        """Defaults (the paper's caption values), then ``QUICK`` if asked, then ``overrides``;
        every unknown key and invalid value reported in one :class:`ParameterError`."""
        data = {**(dict(cls.QUICK) if quick else {}), **dict(overrides or {})}
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise ParameterError(problems(exc, study or cls.__name__, tuple(cls.model_fields))) from None

    def dump(self) -> dict[str, Any]:
        """Plain JSON values (tuples as lists): what is stored and hashed."""
        return self.model_dump(mode="json")

    def to_json(self) -> str:
        return json.dumps(self.dump(), sort_keys=True)


C = TypeVar("C", bound=StudyConfig)


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _message(err: Mapping[str, Any]) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = f", got {_show(err.get('input'))}"
    bounds = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"), "less_than": ("<", "lt"),
              "less_than_equal": ("<=", "le")}
    if kind in bounds:
        op, key = bounds[kind]
        return f"must be {op} {_num(ctx[key])}{got}"
    if kind == "finite_number":
        return "must be a finite number" + got
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return "must be an integer" + got
    if kind in ("float_type", "float_parsing"):
        return "must be a number" + got
    if kind in ("bool_type", "bool_parsing"):
        return "must be true or false" + got
    if kind == "string_type":
        return "must be a string" + got
    if kind == "literal_error":
        allowed = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        return (f"must be one of {tuple(allowed)}" + got
                + close_match(str(err.get("input")), allowed))
    if kind == "too_short":
        n = ctx.get("min_length", 1)
        return ("must not be empty" if n == 1 else f"must have at least {n} items") + got
    if kind == "too_long":
        return f"must have at most {ctx.get('max_length')} items" + got
    if kind in ("tuple_type", "list_type"):
        return "must be a list" + got
    if kind == "dict_type":
        return "must be a table" + got
    if kind in ("value_error", "assertion_error"):
        return str(ctx.get("error", err["msg"]))
    return str(err["msg"]) + got


def problems(exc: ValidationError, study: str, fields: Sequence[str]) -> list[tuple[str, str]]:
    """``(field, message)`` pairs of a pydantic ValidationError, worded as the package words them."""
    out: list[tuple[str, str]] = []
    errors = exc.errors()
    deep = {e["loc"][0] for e in errors if len(e["loc"]) > 1}
    for e in errors:
        loc = e["loc"]
        if not loc:  # a model validator: it says which fields it concerns
            error = (e.get("ctx") or {}).get("error")
            if isinstance(error, ParameterError):
                out += error.problems
            else:
                out.append(("config", _message(e)))
            continue
        name = str(loc[0])
        if e["type"] == "extra_forbidden":
            out.append((name, f"unknown {study} setting" + close_match(name, fields)))
            continue
        if e["type"] == "too_short" and len(loc) == 1 and name in deep:
            continue  # the items' own errors say why the list came out short
        if len(loc) > 1:
            where = ".".join(str(x) for x in loc[1:] if not isinstance(x, str) or x not in ("function-after",))
            out.append((name, f"item {where}: {_message(e)}"))
        else:
            out.append((name, _message(e)))
    return out
