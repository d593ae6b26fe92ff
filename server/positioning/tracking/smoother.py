"""Fixed-interval Rauch-Tung-Striebel smoother over a track's stored nodes.

For nodes ``k = 0 .. n-1`` with posteriors ``(x_k, P_k)``, and for each ``k+1`` the prior
``(x^-_{k+1}, P^-_{k+1})`` and the transition Jacobian ``F_{k+1}`` from ``k``:
``C_k = P_k F_{k+1}^T (P^-_{k+1})^-1``, ``x^s_k = x_k + C_k (x^s_{k+1} - x^-_{k+1})``,
``P^s_k = P_k + C_k (P^s_{k+1} - P^-_{k+1}) C_k^T`` (Rauch, Tung and Striebel 1965), with the
heading difference wrapped. A node marked ``reset`` (the track restarted from a lamp) starts
a new interval.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._util import wrap_angle
from ..types import FloatArray
from .types import IPSI, Node


def rts_smooth(nodes: Sequence[Node]) -> list[tuple[FloatArray, FloatArray]]:
    """Smoothed ``(x, P)`` at every node, in order.

    Parameters
    ----------
    nodes : sequence of Node
        Consecutive nodes of one track (``nodes[k].F`` leads from ``nodes[k-1]``).

    Returns
    -------
    list of (ndarray, ndarray)
    """
    n = len(nodes)
    if n == 0:
        return []
    xs: list[FloatArray] = [np.empty(0)] * n
    Ps: list[FloatArray] = [np.empty(0)] * n
    xs[-1], Ps[-1] = nodes[-1].x.copy(), nodes[-1].P.copy()
    for k in range(n - 2, -1, -1):
        cur, nxt = nodes[k], nodes[k + 1]
        if nxt.reset:
            # The track restarted at k+1: nothing after it informs what came before.
            xs[k], Ps[k] = cur.x.copy(), cur.P.copy()
            continue
        # C = P F^T Pp^-1 via a solve with the symmetric prior.
        C = np.linalg.solve(nxt.P_pred, nxt.F @ cur.P).T
        d = xs[k + 1] - nxt.x_pred
        d[IPSI] = wrap_angle(float(d[IPSI]))
        x = cur.x + C @ d
        x[IPSI] = wrap_angle(float(x[IPSI]))
        P = cur.P + C @ (Ps[k + 1] - nxt.P_pred) @ C.T
        xs[k], Ps[k] = x, 0.5 * (P + P.T)
    return list(zip(xs, Ps, strict=True))
