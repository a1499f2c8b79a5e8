"""Result objects: immutable bundles of arrays whose fields are documented properties.

A result class lists its fields with :func:`field`, each a real ``property`` whose
docstring gives the shape, the frame and the unit; the constructor takes the fields in
that order (positionally or by name). Results hold arrays, so they compare by identity:
``==`` never asks numpy for the truth value of an array.

A result's arrays are read-only: the constructor stores a read-only view of each array
it is given (the array passed in, perhaps the caller's, is left as it was), so that
``sweep.q[0] = 1`` raises instead of changing a result another part of the program
reads. A class whose construction sits on a one-state hot path sets
``_writable_arrays = True`` and says so: :class:`cbkit.dynamics.Dynamics` (a view and
its flag cost about 0.5 us an array, a third of a one-state inverse dynamics; its
arrays are fresh for each call and shared with nothing in cbkit). ``np.array(field)``
gives a writable copy.
"""

from __future__ import annotations

from typing import Any, dataclass_transform

__all__ = ["Result", "field", "read_only"]


_REQUIRED = object()


def read_only(value: Any) -> Any:
    """A read-only view of a writable array (numpy's or any with ``view`` and
    ``setflags``); anything else as it is. The array given keeps its own flags."""
    flags = getattr(value, "flags", None)
    if flags is None or not getattr(flags, "writeable", False) or not hasattr(value, "view"):
        return value
    view = value.view()
    view.setflags(write=False)
    return view


class _Field(property):
    """A read-only result field (a property reading the value the constructor stored)."""

    def __init__(self, doc: str, default: Any = _REQUIRED):
        super().__init__(self._read, doc=doc)
        self.name = ""
        self.default = default

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def _read(self, obj) -> Any:
        return obj.__dict__[self.name]


def field(doc: str, default: Any = _REQUIRED) -> Any:
    """A result field with its docstring (shape, frame, unit) and, optionally, the value
    it takes when the constructor is not given one (never a mutable one)."""
    return _Field(doc, default)


def _constructor(cls):
    """An ``__init__`` taking the fields in order (as dataclasses build theirs): one
    assignment a field, so that building a result costs no more than a tuple."""
    params, defaults = [], {}
    for name in cls._fields:
        default = getattr(cls, name).default
        if default is _REQUIRED:
            params.append(name)
        else:
            defaults[f"_default_{name}"] = default
            params.append(f"{name}=_default_{name}")
    wrap = "{}" if cls._writable_arrays else "_read_only({})"
    body = "".join(f"    d[{name!r}] = {wrap.format(name)}\n" for name in cls._fields) or "    pass\n"
    source = f"def __init__(self, {', '.join(params)}):\n    d = self.__dict__\n" + body
    namespace: dict[str, Any] = dict(defaults, _read_only=read_only)
    exec(source, namespace)  # noqa: S102  (built from the field names of the class, nothing else)
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    return init


@dataclass_transform(frozen_default=True, field_specifiers=(field,))
class Result:
    """Base of cbkit's result objects (see the module docstring).

    Type checkers see each subclass as a frozen dataclass: a field written
    ``tau: np.ndarray = field("...")`` is an attribute of that type and a parameter of the
    constructor, in order (``typing.dataclass_transform``); the constructor itself is
    built at class creation (:func:`_constructor`).
    """

    _fields: tuple[str, ...] = ()
    #: True: store arrays as given, writable (a hot path's result; see the module docstring)
    _writable_arrays: bool = False

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls._fields = cls._fields + tuple(k for k, v in vars(cls).items() if isinstance(v, _Field))
        cls.__init__ = _constructor(cls)

    def __setattr__(self, name: str, value) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __repr__(self) -> str:
        def show(v):
            shape = getattr(v, "shape", None)
            return f"shape {shape}" if shape is not None else repr(v) if len(repr(v)) <= 40 else type(v).__name__

        return f"{type(self).__name__}(" + ", ".join(f"{k}: {show(self.__dict__[k])}" for k in self._fields) + ")"
