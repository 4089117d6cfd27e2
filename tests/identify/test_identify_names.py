"""Names that do not trap: no function of the identification is re-exported under the name of
a module, so ``import wrenchid.identify.<module> as m`` gives the module."""

from __future__ import annotations

import importlib
import pkgutil
import types

import wrenchid
import wrenchid.identify


def test_every_identify_module_is_importable_by_its_dotted_name() -> None:
    names = [m.name for m in pkgutil.iter_modules(wrenchid.identify.__path__)]
    assert {"api", "prepare", "validate", "provenance", "stand", "flight"} <= set(names)
    for name in names:
        module = importlib.import_module(f"wrenchid.identify.{name}")
        # the package attribute of a module's name is that module, not a re-exported function
        assert getattr(wrenchid.identify, name) is module, name


def test_wrenchid_identify_is_the_package() -> None:
    import wrenchid.identify.stand as stand

    assert isinstance(wrenchid.identify, types.ModuleType)
    assert stand.__name__ == "wrenchid.identify.stand"
    # the public API named in the package docstring
    for name in ("identify", "identify_recordings", "IdentifyOptions", "IdentificationResult",
                 "identify_stand", "identify_rotor_stand", "identify_flight"):
        assert name in wrenchid.identify.__all__ and name in (wrenchid.identify.__doc__ or "")
    assert wrenchid.IdentifyOptions is wrenchid.identify.IdentifyOptions
