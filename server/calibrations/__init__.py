"""Calibrations (docs/api.md#references-and-calibrations): Chen's reference observations and
the optical-centre calibration made from three of them; a camera profile's intrinsics from
views of a board and its rolling-shutter row time from frames of PWM lamps.

``endpoints`` (HTTP: status codes, ETags, ``If-Match``, the upload bodies), ``schemas``
(pydantic bodies, and the mappings from a body to a domain value and from a row or a result to
a response), ``domain`` (the values the services take and return), and one service module per
workflow: ``service`` (Chen), ``reference_frames``, ``intrinsics``, ``row_time``. The SQL is in
``server/db/repositories.py`` (the project keeps all SQL under ``server/db``).
"""
