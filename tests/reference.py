"""Plain-loop reference implementations, to cross-check the vectorised code."""

import numpy as np


def surface_tables(faces, n):
    """Loop versions of SurfaceTable's arrays, as Python containers."""
    halfedges = {}
    for f, tri in enumerate(faces):
        for k in range(3):
            a, b = int(tri[k]), int(tri[(k + 1) % 3])
            halfedges[(a, b)] = 3 * f + k
    twin = {}
    for (a, b), h in halfedges.items():
        twin[h] = halfedges.get((b, a), -1)
    edges = sorted({(min(a, b), max(a, b)) for (a, b) in halfedges})
    wings = {}
    for a, b in edges:
        w = []
        for s, t in ((a, b), (b, a)):
            h = halfedges.get((s, t))
            if h is None:
                w.append(-1)
            else:
                tri = faces[h // 3]
                w.append(int([x for x in tri if x not in (s, t)][0]))
        wings[(a, b)] = tuple(w)
    vf = {i: [] for i in range(n)}
    for f, tri in enumerate(faces):
        for k in range(3):
            vf[int(tri[k])].append((f, int(tri[(k + 1) % 3]), int(tri[(k + 2) % 3])))
    vv = {i: set() for i in range(n)}
    for a, b in edges:
        vv[a].add(b)
        vv[b].add(a)
    boundary = set()
    for a, b in edges:
        if wings[(a, b)][0] < 0 or wings[(a, b)][1] < 0:
            boundary |= {a, b}
    return {"twin": twin, "edges": edges, "wings": wings, "vf": vf, "vv": vv,
            "boundary": boundary}


def shoelace(points):
    """Signed area of a closed polygon, one point at a time."""
    total = 0.0
    n = len(points)
    x0, y0 = points[0]
    for i in range(n):
        xa, ya = points[i][0] - x0, points[i][1] - y0
        xb, yb = points[(i + 1) % n][0] - x0, points[(i + 1) % n][1] - y0
        total += xa * yb - ya * xb
    return 0.5 * total


def area_node_loop(points, order, closed=True, fixed=()):
    """Thesis Alg 2 applied point by point in the given order."""
    x = np.array(points, dtype=float)
    n = len(x)
    for k in order:
        if k in fixed:
            continue
        if not closed and (k == 0 or k == n - 1):
            continue
        x0, x2 = x[(k - 1) % n], x[(k + 1) % n]
        c = x2 - x0
        perp = np.array([-c[1], c[0]])
        a2 = perp @ (x[k] - x0)
        x[k] = 0.5 * (x0 + x2) + a2 / (c @ c) * perp
    return x


def tsur_2d_loop(points, order, closed=True):
    """
    Thesis Alg 6 (TSUR 2-D) as printed: l = |X3 - X0| / 3, h = A / (2 l),
    tau = (X3 - X0) / |X3 - X0|, n = (tau_y, -tau_x), X1 = X0 + l tau + h n,
    X2 = X0 + 2 l tau + h n, with A the signed area of X0 X1 X2 X3 (counter-clockwise
    positive: for a counter-clockwise loop the outward side n is to the right of tau,
    and X0 X1 X2 X3 over it runs counter-clockwise).
    """
    x = np.array(points, dtype=float)
    n = len(x)
    for k in order:
        if not closed and (k < 1 or k + 2 > n - 1):
            continue
        i0, i1, i2, i3 = (k - 1) % n, k % n, (k + 1) % n, (k + 2) % n
        X0, X1, X2, X3 = x[i0], x[i1], x[i2], x[i3]

        def tri(a, b, c):  # signed area, counter-clockwise positive
            return 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))

        area = tri(X0, X1, X2) + tri(X0, X2, X3)
        length = np.linalg.norm(X3 - X0) / 3.0
        h = area / (2.0 * length)
        tau = (X3 - X0) / np.linalg.norm(X3 - X0)
        nrm = np.array([tau[1], -tau[0]])
        x[i1] = X0 + length * tau + h * nrm
        x[i2] = X0 + 2 * length * tau + h * nrm
    return x


def volume_node_loop(vertices, faces, order):
    """Thesis Alg 4, one vertex after the other (interior vertices of `order`)."""
    x = np.array(vertices, dtype=float)
    ref = surface_tables(faces, len(x))
    for i in order:
        ring = sorted(ref["vv"][i])
        d = x[ring].mean(axis=0) - x[i]
        A = np.zeros(3)
        for _f, b, c in ref["vf"][i]:
            A += np.cross(x[b] - x[i], x[c] - x[i])
        nh = A / np.linalg.norm(A)
        x[i] = x[i] + d - (d @ nh) * nh
    return x
