"""What the fill and smoothing registries share: parameter classes and a lazily loaded registry.

A method is a frozen keyword-only dataclass whose fields are its parameters (``__init__`` only stores
them; :meth:`ParamClass.validate` rejects bad values with the standard message). A :class:`Registry`
imports its method modules on first use; each module adds its classes with ``@registry.register``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from importlib import import_module
from typing import Any, ClassVar, Generic, TypeVar

from ._errors import ParameterError

__all__ = ["ParamClass", "Registry"]


@dataclass(frozen=True, kw_only=True)
class ParamClass:
    """Base of registered methods: a name, a one-line summary and validated keyword parameters."""

    name: ClassVar[str] = ""
    #: one line for ``--help`` and the docs
    summary: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`~skelfix.ParameterError` (via ``check_param``) for a bad parameter."""

    def get_params(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"


T = TypeVar("T", bound=ParamClass)


class Registry(Generic[T]):
    """Methods of one kind by name, from the modules ``package.<module>`` imported on first use.

    Parameters
    ----------
    package
        The package holding the method modules (``"skelfix.filling"``).
    modules
        Module names inside it, each registering its classes at import.
    base
        The class every method derives from (instances of it pass through :meth:`get` unchanged).
    caller
        The public function named in error messages (``"fill"``, ``"smooth"``).
    kind
        What a method is called in messages (``"Fill method"``).
    """

    def __init__(self, package: str, modules: tuple[str, ...], *, base: type[T], caller: str, kind: str):
        self._package = package
        self._modules = modules
        self._base = base
        self._caller = caller
        self._kind = kind
        self._classes: dict[str, type[T]] = {}
        self._loaded = False

    def register(self, cls: type[T]) -> type[T]:
        """Class decorator adding ``cls`` under ``cls.name``."""
        if not cls.name:
            raise TypeError(f"{cls.__name__} has no 'name'")
        self._classes[cls.name] = cls
        return cls

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            for mod in self._modules:
                import_module(f"{self._package}.{mod}")

    def all(self) -> dict[str, type[T]]:
        """Registered classes by name."""
        self._load()
        return dict(self._classes)

    def get(self, method: str | T, /, **params: Any) -> T:
        """An instance of the method called ``method`` with ``params`` (or ``method`` itself)."""
        if isinstance(method, self._base):
            if params:
                raise ParameterError(
                    f"Pass parameters either in the {type(method).__name__} instance or as keywords, not both."
                )
            return method
        self._load()
        if method not in self._classes:
            raise ParameterError(
                f"The 'method' parameter of {self._caller} must be one of {sorted(self._classes)}. "
                f"Got {method!r} instead."
            )
        cls = self._classes[method]  # type: ignore[index]
        unknown = set(params) - set(cls.param_names())
        if unknown:
            raise ParameterError(
                f"{self._kind} {method!r} has no parameter(s) {sorted(unknown)}; "
                f"its parameters are {list(cls.param_names())}."
            )
        return cls(**params)


