"""python-can without the price of its MF4 plug-in, for the command line.

``import can`` imports every log format python-can ships (``can/__init__`` → ``can.io`` → ``can.io.logger`` and
``can.io.player`` → ``can.io.mf4``), and ``can.io.mf4`` does ``try: import asammdf``: with asammdf installed that
one line imports asammdf, pandas, polars and pyarrow — 0.7 s and about 60 MB here (``python -X importtime -c
'import can'``), paid by every bus command although only an MF4 log needs it.

:func:`defer_mf4` (called once by the ``hil-ecu`` entry point, before anything imports python-can) makes that one
import, from that one module, fail as if asammdf were absent, so python-can takes its own "asammdf not installed"
branch. :func:`ensure_mf4` undoes it where an MF4 file is actually read or written: it re-executes ``can.io.mf4``
(``importlib.reload``, the module's own code, unchanged), after which python-can's MF4 reader and writer work as
usual. Nothing in python-can is modified, and a process that never calls :func:`defer_mf4` (a library user, the
tests) imports python-can exactly as python-can does.
"""

from __future__ import annotations

import sys

TYPE_CHECKING = False  # typing is only for the type checker: ``hil-ecu --help`` starts without it
if TYPE_CHECKING:
    from typing import Any

_MF4_MODULE = "can.io.mf4"


class _DeferAsammdf:
    """A ``sys.meta_path`` finder refusing ``asammdf`` to python-can's MF4 module while deferring; every other
    importer gets it as usual (``importlib.abc.MetaPathFinder``'s protocol, without importing importlib.abc)."""

    active = False

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> None:
        if not self.active or fullname.split(".")[0] != "asammdf":
            return None
        frame = sys._getframe(1)
        while frame is not None:
            if frame.f_globals.get("__name__") == _MF4_MODULE:
                raise ModuleNotFoundError(f"asammdf deferred until an MF4 log is used ({__name__})", name=fullname)
            frame = frame.f_back  # type: ignore[assignment]
        return None


_FINDER = _DeferAsammdf()


def defer_mf4() -> bool:
    """Defer asammdf for the coming ``import can``; False when python-can is already imported (nothing to gain)."""
    if "can" in sys.modules:
        return False
    if _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)
    _FINDER.active = True
    return True


def mf4_deferred() -> bool:
    """True while python-can's MF4 reader and writer are held back by :func:`defer_mf4`."""
    module = sys.modules.get(_MF4_MODULE)
    return module is not None and getattr(module, "asammdf", None) is None and _FINDER.active


def ensure_mf4() -> None:
    """Make python-can's MF4 reader and writer usable (imports asammdf, if installed, into ``can.io.mf4``)."""
    import importlib
    import importlib.util

    _FINDER.active = False
    module = sys.modules.get(_MF4_MODULE)
    if module is None or getattr(module, "asammdf", None) is not None:
        return
    if importlib.util.find_spec("asammdf") is None:
        return  # not installed: python-can's own "install asammdf" error stands
    importlib.reload(module)


def frame_sender(bus: Any) -> Any:
    """``bus.send``, or, for python-can's own virtual bus, one that skips the frames nobody can receive.

    ``VirtualBus.send`` deep-copies a frame for every other bus on its channel; with none there (a fast-forward
    run alone on its channel) it still costs about 1.3 us a frame, 8 % of a WLTC run's CPU (``benchmarks/
    bench_rig.py``). The test is python-can's own state: ``channel`` is the list of the queues of every bus on
    the channel (a bus joining later gets the next frame), and a closed bus still raises as ``send`` does.
    Any other bus, and a virtual bus that receives its own messages, gets ``bus.send`` itself.
    """
    from can.interfaces.virtual import VirtualBus

    queues = getattr(bus, "channel", None)
    if type(bus) is not VirtualBus or bus.receive_own_messages or not isinstance(queues, list) \
            or not hasattr(bus, "_open"):
        return bus.send
    send = bus.send

    def send_if_heard(msg: Any, timeout: float | None = None) -> None:
        if len(queues) > 1 or not bus._open:
            send(msg, timeout)

    return send_if_heard
