"""API keys: who may call what (docs/api.md#keys).

``endpoints`` (HTTP), ``service`` (issuing, revoking, checking a presented secret; takes plain
values, returns rows and domain values), ``schemas`` (pydantic bodies), ``domain`` (scopes and
their grants, the ``Principal`` a request acts as, ``KeyRefused``, ``IssuedKey``, the
request's ``KeyCheck``). The SQL is in ``server/db/repositories.py``; the request-side checks
(``Caller``: the key against the route policy's scope, and its reach) are
``server/api/deps.py``.
"""
