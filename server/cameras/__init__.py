"""Camera profiles: a phone model's intrinsics, rolling shutter and photodiode.

``endpoints`` (HTTP: status codes, ETags, headers), ``service`` (the rules; takes domain values,
returns rows), ``schemas`` (pydantic bodies), ``domain`` (the domain values and the one mapping
from a profile to the positioning model). The SQL is in ``server/db/repositories.py`` (the
project keeps all SQL under ``server/db``). Calibrating a profile (checkerboard intrinsics,
row time) is the ``server/calibrations`` package.
"""
