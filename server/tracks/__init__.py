"""Tracks: a continuous trajectory of a walking phone from lamp observations and its IMU.

``endpoints`` (HTTP), ``service`` (orchestration, typed results), ``schemas`` (pydantic).
The SQL is in ``server/db/track_repositories.py`` (the project keeps all SQL under
``server/db``), the estimator in ``server/positioning/tracking``.
"""
