"""Buildings, their levels and their lamps: the survey's data.

``endpoints`` (HTTP: status codes, ETags, headers), ``service`` (the rules; takes domain values,
returns rows), ``schemas`` (pydantic bodies), ``domain`` (the domain values and the one mapping
from a lamp row to the positioning model and the cache's lamp). The SQL is in
``server/db/repositories.py`` (the project keeps all SQL under ``server/db``).
"""
