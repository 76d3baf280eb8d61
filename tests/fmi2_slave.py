"""An FMI 2.0 co-simulation FMU's binary called through ctypes, for the tests that make
the calls a master must not: every call returns the status the FMU gave (fmpy raises
on an error and checks arguments itself), a component or an array may be ``None``
(NULL), and the logger keeps each (status, message). Only ctypes is imported, so a
subprocess that may crash loads it quickly."""

from __future__ import annotations

import ctypes as C

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
CO_SIMULATION = 1

LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
ALLOCATE = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
FREE = C.CFUNCTYPE(None, C.c_void_p)


class Callbacks(C.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOCATE), ("freeMemory", FREE),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]


_LIBC = C.CDLL(None)  # the process's C library: the FMU's memory comes from malloc
_LIBC.calloc.restype, _LIBC.calloc.argtypes = C.c_void_p, [C.c_size_t, C.c_size_t]
_LIBC.free.restype, _LIBC.free.argtypes = None, [C.c_void_p]

_VR, _REAL = C.POINTER(C.c_uint), C.POINTER(C.c_double)
_INSTANCE = [C.c_void_p]
#: The result type and the argument types of each function the tests call.
SIGNATURES = {
    "fmi2Instantiate": (C.c_void_p, [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p,
                                     C.POINTER(Callbacks), C.c_int, C.c_int]),
    "fmi2FreeInstance": (None, _INSTANCE),
    "fmi2SetDebugLogging": (C.c_int, [C.c_void_p, C.c_int, C.c_size_t, C.POINTER(C.c_char_p)]),
    "fmi2SetupExperiment": (C.c_int, [C.c_void_p, C.c_int, C.c_double, C.c_double, C.c_int,
                                      C.c_double]),
    "fmi2EnterInitializationMode": (C.c_int, _INSTANCE),
    "fmi2ExitInitializationMode": (C.c_int, _INSTANCE),
    "fmi2Terminate": (C.c_int, _INSTANCE),
    "fmi2Reset": (C.c_int, _INSTANCE),
    "fmi2DoStep": (C.c_int, [C.c_void_p, C.c_double, C.c_double, C.c_int]),
    "fmi2GetReal": (C.c_int, [C.c_void_p, _VR, C.c_size_t, _REAL]),
    "fmi2SetReal": (C.c_int, [C.c_void_p, _VR, C.c_size_t, _REAL]),
    "fmi2GetInteger": (C.c_int, [C.c_void_p, _VR, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2GetFMUstate": (C.c_int, [C.c_void_p, C.POINTER(C.c_void_p)]),
}


def load(path: str) -> C.CDLL:
    """The FMU binary at ``path``, its functions typed (:data:`SIGNATURES`)."""
    library = C.CDLL(path)
    for name, (result, arguments) in SIGNATURES.items():
        function = getattr(library, name)
        function.restype, function.argtypes = result, arguments
    return library


def references(vr):
    """A C array of value references, or NULL for ``None``."""
    return None if vr is None else (C.c_uint * len(vr))(*vr)


def reals(values):
    """A C array of doubles, or NULL for ``None``."""
    return None if values is None else (C.c_double * len(values))(*values)


class Slave:
    """One instance of the FMU of ``library`` (:func:`load`), its statuses returned."""

    def __init__(self, library: C.CDLL, guid: str, name: str = "slave"):
        self.library = library
        self.log: list[tuple[int, str]] = []
        self._callbacks = Callbacks(LOGGER(self._logged), ALLOCATE(_LIBC.calloc),
                                    FREE(_LIBC.free), None, None)  # alive as long as self
        self.c = library.fmi2Instantiate(name.encode(), CO_SIMULATION, guid.encode(), b"",
                                         C.byref(self._callbacks), 0, 1)
        assert self.c, "fmi2Instantiate returned NULL"

    def _logged(self, environment, instance, status, category, message):
        self.log.append((status, message.decode()))

    def call(self, function: str, *arguments, component=...):
        """``function`` of the FMI API on this instance (or on ``component``)."""
        return getattr(self.library, function)(self.c if component is ... else component,
                                               *arguments)

    def setup(self, stop: float | None = None) -> int:
        return self.call("fmi2SetupExperiment", 0, 0.0, 0.0, stop is not None, stop or 0.0)

    def enter(self) -> int:
        return self.call("fmi2EnterInitializationMode")

    def exit(self) -> int:
        return self.call("fmi2ExitInitializationMode")

    def step(self, t: float, h: float) -> int:
        return self.call("fmi2DoStep", t, h, 1)

    def terminate(self) -> int:
        return self.call("fmi2Terminate")

    def reset(self) -> int:
        return self.call("fmi2Reset")

    def free(self) -> None:
        self.call("fmi2FreeInstance")

    def get(self, vr: list[int]) -> tuple[int, list[float]]:
        """(status, the values of ``vr``)."""
        values = (C.c_double * len(vr))()
        status = self.call("fmi2GetReal", references(vr), len(vr), values)
        return status, list(values)

    def set(self, vr: list[int], values: list[float]) -> int:
        return self.call("fmi2SetReal", references(vr), len(vr), reals(values))
