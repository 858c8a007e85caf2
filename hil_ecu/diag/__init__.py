"""Diagnostics of the rig: OBD-II and UDS servers per ECU, the ELM327 emulator and tester helpers.

``source`` (what the rig provides) → ``logic`` (pure server, one per ECU, services in ``uds/`` and
``obd``) → ``server`` (ISO-TP on a python-can bus) ← ``client`` / ``elm327`` (testers).
Tables: ``addresses`` (CAN IDs), ``measuring`` (DIDs and blocks), ``obd.PIDS``, ``uds.SERVICES``.
"""
