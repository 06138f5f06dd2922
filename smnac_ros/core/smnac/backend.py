"""
Which code runs the SMNAC's laws: the same functions compiled by numba, or run by Python.

``Smnac(..., backend=...)`` takes one of :data:`BACKENDS` (python-control's ``method=``
pattern):

- ``compiled``: :func:`~smnac_ros.core.smnac.laws.sample` and
  :func:`~smnac_ros.core.smnac.laws.reference_sample` compiled with numba, every law they call
  compiled with them (``numba.extending.register_jitable`` of each function of
  :data:`~smnac_ros.core.smnac.laws.LAWS`: the plain functions themselves, no copy). A
  :class:`~smnac_ros.core.errors.ConfigError` says why when it cannot be had here.
- ``python``: the same functions, run by Python (about a hundred times slower; what runs
  without numba).
- ``auto`` (the default): ``compiled`` when numba can compile here, else ``python``; the
  chosen :class:`Backend` says why.

numba loads at the first controller that asks for ``compiled`` or ``auto`` (not at import:
``smnac --help`` never pays for it). It keeps the compiled code in ``__pycache__`` beside
laws.py, or in its user-wide cache (``NUMBA_CACHE_DIR``) where that is read-only: an empty
cache costs a compile of several seconds for each network size (the state record's layout
depends on the number of neurons), a warm one about 0.2 s on top of numba's own import.
The nodes take their default from the environment variable ``SMNAC_BACKEND``
(:func:`default_backend`).
"""

from __future__ import annotations

import os
from typing import Any, Callable, NamedTuple

import numpy as np

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.smnac import laws

__all__ = ['Backend', 'BACKENDS', 'select', 'default_backend', 'warm_up', 'ENVIRONMENT']

#: the values of ``backend``
BACKENDS = ('auto', 'compiled', 'python')
#: the environment variable the nodes take their backend from
ENVIRONMENT = 'SMNAC_BACKEND'


class Backend(NamedTuple):
    """The functions that take a sample, and which they are."""

    #: ``compiled`` or ``python``
    name: str
    #: why ``auto`` chose ``python`` ('' otherwise)
    why: str
    #: :func:`~smnac_ros.core.smnac.laws.sample`, compiled or not
    sample: Callable[..., tuple[int, Any, Any]]
    #: :func:`~smnac_ros.core.smnac.laws.reference_sample`, compiled or not
    reference_sample: Callable[..., tuple[int, Any]]

    def describe(self) -> str:
        """Return a line for a log: which backend runs, and why when auto fell back."""
        if self.name == 'compiled':
            return 'samples on the compiled laws (numba)'
        return f'samples on the Python laws ({self.why})' if self.why else \
            'samples on the Python laws'


def _python_sample(gains: Any, state: Any, *sample: Any) -> tuple[int, Any, Any]:
    """Run :func:`~smnac_ros.core.smnac.laws.sample` in Python (fields read by attribute)."""
    return laws.sample(gains.view(np.recarray), state.view(np.recarray), *sample)


def _python_reference_sample(gains: Any, state: Any, *sample: Any) -> tuple[int, Any]:
    """Run :func:`~smnac_ros.core.smnac.laws.reference_sample` in Python."""
    return laws.reference_sample(gains.view(np.recarray), state.view(np.recarray), *sample)


PYTHON = Backend('python', '', _python_sample, _python_reference_sample)
#: the compiled backend once made, or the reason it cannot be had
_compiled: Backend | str | None = None


def _compile() -> Backend | str:
    """Return the compiled backend, or why numba cannot give it here."""
    try:
        import numba
        from numba.extending import register_jitable
    except Exception as exc:  # noqa: BLE001 - no numba, or a numba that cannot load here
        return f'no numba ({type(exc).__name__}: {exc})'
    if numba.config.DISABLE_JIT:  # "compiled" would be Python run by numba's stand-in
        return 'NUMBA_DISABLE_JIT is set'
    try:
        for law in laws.LAWS:
            register_jitable(law)
        sample = numba.njit(cache=True)(laws.sample)
        reference_sample = numba.njit(cache=True)(laws.reference_sample)
    except Exception as exc:  # noqa: BLE001 - numba refuses (no writable cache, ...)
        return f'numba cannot compile here ({type(exc).__name__}: {exc})'
    return Backend('compiled', '', sample, reference_sample)


def select(name: str = 'auto') -> Backend:
    """
    Return the backend called ``name`` (one of :data:`BACKENDS`).

    Raises :class:`ConfigError` for an unknown name, and for ``compiled`` where numba cannot
    compile (the message says why).
    """
    global _compiled
    if name not in BACKENDS:
        raise ConfigError(f'backend must be one of {", ".join(BACKENDS)}, got {name!r}')
    if name == 'python':
        return PYTHON
    if _compiled is None:
        _compiled = _compile()
    if isinstance(_compiled, Backend):
        return _compiled
    if name == 'compiled':
        raise ConfigError(f'backend compiled is not available here: {_compiled}')
    return PYTHON._replace(why=f'auto: {_compiled}')


def default_backend(environ: Any = None) -> str:
    """Return the backend the environment asks for (``SMNAC_BACKEND``, default ``auto``)."""
    environ = os.environ if environ is None else environ
    name = environ.get(ENVIRONMENT, '') or 'auto'
    if name not in BACKENDS:
        raise ConfigError(f'{ENVIRONMENT} must be one of {", ".join(BACKENDS)}, got {name!r}')
    return name


def warm_up(sizes: tuple[int, ...] = (9,)) -> str:
    """
    Load the compiled laws for networks of ``sizes`` neurons; return a line saying what runs.

    Where numba's cache has none, they are compiled into it (seconds a size). One update, one
    observe with and one without a measured ``x`` for each size: every function the nodes
    call. ``make venv`` runs it, so that no node start waits seconds for a compile.
    """
    from smnac_ros.core.smnac.config import SmnacConfig
    from smnac_ros.core.smnac.controller import Smnac

    backend = select('auto')
    if backend.name != 'compiled':
        return f'SMNAC laws: Python ({backend.why})'
    for m in sizes:
        centres = 'grid' if round(m ** 0.5) ** 2 == m else 'axes'
        ctrl = Smnac(SmnacConfig(neurons=m, centres=centres), backend='compiled')
        ctrl.update(0.0, (0.1, 0.0), (0.1, 0.0))
        ctrl.observe(0.1, (0.1, 0.0))
        ctrl.observe(0.2, (0.1, 0.0), (0.1, 0.0))
    return f'SMNAC laws: compiled (numba), for {", ".join(map(str, sizes))} neurons'
