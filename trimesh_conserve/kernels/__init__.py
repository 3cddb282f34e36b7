"""
Compiled kernels (numba) and their numpy twins.

``get_backend(name)`` returns the module that implements the sweep kernels:
``"numba"`` (compiled, each independent batch in parallel), ``"numpy"``
(vectorised per batch) or ``"auto"`` (numba when it imports, else numpy). Both have
the same functions with the same signatures and give the same results up to
round-off.
"""

from . import _numpy

__all__ = ["get_backend", "have_numba"]

_numba_module = None
_numba_error = None


def _load_numba():
    global _numba_module, _numba_error
    if _numba_module is None and _numba_error is None:
        try:
            from . import _numba as module
        except Exception as exc:  # numba missing or broken on this platform
            _numba_error = exc
        else:
            _numba_module = module
    return _numba_module


def have_numba():
    """True when the numba kernels can be used."""
    return _load_numba() is not None


def get_backend(name="auto"):
    """
    The kernel module for a backend name.

    Parameters
    ----------
    name : {"auto", "numba", "numpy"}

    Raises
    ------
    ValueError
      For another name, or ``"numba"`` when numba cannot be imported.
    """
    if name == "numpy":
        return _numpy
    if name in ("auto", "numba"):
        module = _load_numba()
        if module is not None:
            return module
        if name == "numba":
            raise ValueError(
                f"backend='numba' was asked for but numba cannot be imported ({_numba_error}); "
                "install numba or use backend='numpy'"
            )
        return _numpy
    raise ValueError(f"`backend` must be 'auto', 'numba' or 'numpy', got {name!r}")


def backend_name(module):
    return "numba" if module is _numba_module and module is not None else "numpy"
