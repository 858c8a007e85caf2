"""scapy's UDS_Scanner and OBD_Scanner over ISOTPSoftSocket on the python-can virtual bus."""

from __future__ import annotations

import pytest

scapy_config = pytest.importorskip("scapy.config")
scapy_config.conf.contribs.setdefault("CAN", {"swap-bytes": False, "remove-padding": True})
scapy_config.conf.contribs.setdefault("ISOTP", {"use-can-isotp-kernel-module": False})

from scapy.contrib.automotive.obd.obd import OBD  # noqa: E402
from scapy.contrib.automotive.obd.scanner import OBD_S01_Enumerator, OBD_S09_Enumerator, OBD_Scanner  # noqa: E402
from scapy.contrib.automotive.uds import UDS  # noqa: E402
from scapy.contrib.automotive.uds_scan import UDS_Scanner, UDS_ServiceEnumerator  # noqa: E402
from scapy.contrib.cansocket_python_can import PythonCANSocket  # noqa: E402
from scapy.contrib.isotp import ISOTPSoftSocket  # noqa: E402

from hil_ecu.diag import obd  # noqa: E402

SERVICES = [0x10, 0x11, 0x14, 0x19, 0x22, 0x23, 0x27, 0x28, 0x2E, 0x31, 0x34, 0x3E, 0x85]


def test_uds_scanner_finds_the_services(rig, channel):
    can_socket = PythonCANSocket(interface="virtual", channel=channel)
    sock = ISOTPSoftSocket(can_socket, tx_id=0x7E0, rx_id=0x7E8, basecls=UDS, padding=True)
    try:
        scanner = UDS_Scanner(sock, test_cases=[UDS_ServiceEnumerator],
                              UDS_ServiceEnumerator_kwargs={"scan_range": SERVICES, "timeout": 0.3})
        scanner.scan(timeout=20)
        enumerator = scanner.get_test_cases_by_class(UDS_ServiceEnumerator)[0]
        nrcs: dict[int, int | None] = {}
        for result in enumerator.results:
            if result.resp is not None:
                raw = bytes(result.resp)
                nrcs[bytes(result.req)[0]] = raw[2] if raw[0] == 0x7F else None
    finally:
        sock.close()
        can_socket.close()
    supported = {sid for sid, nrc in nrcs.items() if nrc != 0x11}
    assert supported == {0x10, 0x11, 0x14, 0x19, 0x22, 0x27, 0x2E, 0x31, 0x3E}
    assert nrcs[0x2E] == 0x7F and nrcs[0x27] == 0x7F and nrcs[0x22] == 0x13
    assert {nrcs[s] for s in (0x23, 0x28, 0x34, 0x85)} == {0x11}


def _obd_scan(channel: str, tx_id: int, enumerator):
    can_socket = PythonCANSocket(interface="virtual", channel=channel)
    sock = ISOTPSoftSocket(can_socket, tx_id=tx_id, rx_id=0x7E8, basecls=OBD, padding=True)
    try:
        scanner = OBD_Scanner(sock, test_cases=[enumerator], **{f"{enumerator.__name__}_kwargs": {"timeout": 0.3}})
        scanner.scan(timeout=20)
        results = scanner.get_test_cases_by_class(enumerator)[0].results
        return {bytes(r.req)[1] for r in results if r.resp is not None and bytes(r.resp)[0] == 0x40 + bytes(r.req)[0]}
    finally:
        sock.close()
        can_socket.close()


def test_obd_scanner_finds_the_pids_functionally(rig, channel):
    # the scanner reads the supported-PID bitmaps, then asks for each PID they announce
    assert _obd_scan(channel, 0x7DF, OBD_S01_Enumerator) == set(obd.ECU_PIDS["ecm"]) | {0x00, 0x20, 0x40, 0x60}


def test_obd_scanner_finds_the_infotypes(rig, channel):
    # multi-frame answers (VIN) need the tester's flow control on the physical ID: scan physically
    assert _obd_scan(channel, 0x7E0, OBD_S09_Enumerator) == {0x00, 0x02, 0x04, 0x0A}
