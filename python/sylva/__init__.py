"""sylva: autonomous precision harvesting with a legged hydraulic harvester.

The C++ SDK lives in the extension ``sylva._sylva``; this package mirrors its modules
(``sylva.core``, ``sylva.io``, ``sylva.mapping``, ...) and adds pure-Python helpers
(CLI, plots, mission scripting).
"""
try:
    from . import _sylva
except ImportError as exc:  # fail loudly: nothing in sylva works without the extension
    raise ImportError(
        "sylva's C++ extension sylva._sylva could not be imported ({}). Build it with "
        "'make build' (then PYTHONPATH=build/python) or install the package with "
        "'pip install --no-build-isolation .'".format(exc)
    ) from exc

__version__ = _sylva.__version__

import sys as _sys

# Re-export every bound C++ module as sylva.<module> (sylva.core, sylva.mapping, ...).
for _name in dir(_sylva):
    _obj = getattr(_sylva, _name)
    if type(_obj).__name__ == "module":
        _sys.modules[__name__ + "." + _name] = _obj
        globals()[_name] = _obj
del _name, _obj, _sys

from ._sylva import Error  # noqa: E402

__all__ = ["__version__", "Error"]
