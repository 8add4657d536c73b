"""Walking on rough terrain: the mean first-passage time (Byl & Tedrake 2009 [1]_).

Terrain model (issue 33): the heel strike that ends step k happens at swing-foot height -e_k
relative to the slope plane through the stance contact, e_k i.i.d. N(0, sigma^2) [m] (e_k > 0
a step down), i.e. step k is taken with ``Disturbance(step_down=e_k)``; afterwards the ground
is the ordinary slope through the new contact. The *mean first-passage time* (MFPT) is the
mean number of completed heel strikes before the failing step (the failing step is not
counted), starting at the fixed point ``x*``.

Two estimates:

* :func:`mfpt_monte_carlo`: ``n_walks`` walks from ``x*``, walk i drawing its e_k from its own
  numpy Generator (``SeedSequence(seed).spawn(n_walks)[i]``, so the result does not depend on
  how the walks are scheduled); a walk that completes ``max_steps`` heel strikes without
  failing is *censored*: it counts as ``max_steps`` in the mean, which is then a lower bound
  (``censored`` says how many; ``mean_is_lower_bound``). Standard error: the sample standard
  deviation / sqrt(n_walks).
* :func:`mfpt_markov_chain`: where failures are too rare for Monte Carlo (small sigma), the
  section is discretized on a grid of chosen coordinates (the others from ``complete``, by
  default held at the values of ``x*``), the terrain on ``n_terrain`` bins of width
  9 sigma / n_terrain over +-4.5 sigma (bin probabilities from the normal CDF, each bin walked
  at its midpoint; beyond +-4.5 sigma counts as a failure, 6.8e-6 per step); each step's end
  state is spread over the grid nodes around it by multilinear interpolation weights; an end
  state outside the grid is a failure (its probability is reported as ``leak``). With Q the
  transition matrix among the grid nodes (rows sum to the survival probability) and ``w*`` the
  interpolation weights of ``x*``, the estimate is::

      mean = w*^T N,   (I - Q) N = Q 1

  (N_i: expected completed heel strikes from node i). Byl & Tedrake's metastable form,
  ``lambda2 / (1 - lambda2)`` with lambda2 the largest eigenvalue of Q (1/(1 - lambda2) counts
  the failing step too), is reported beside it in ``detail``.

Both run their walks or transitions through a ``map``-like callable (``map(fn, items)``,
e.g. a process pool's ``map``); ``fn`` and the step map must then be picklable (the reference
walkers are; for an Exudyn map pass a :class:`~exuwalker.analysis.basin.FactoryStepMap`).

References
----------
.. [1] K. Byl, R. Tedrake (2009), *Metastable walking machines*, Int. J. Robotics Research
   28(8).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from ..walker.params import ModelError, STATE_NAMES

from ..hybrid.stepmap import capability
from ..walker.disturbance import Disturbance

__all__ = ["RoughTerrainOptions", "MFPTResult", "mfpt_monte_carlo", "mfpt_markov_chain", "check_sigma",
           "terrain_bins"]

#: terrain bins cover +-TAIL sigma; beyond counts as a failure
TAIL = 4.5


def check_sigma(sigma) -> float:
    """The terrain's standard deviation sigma [m] as a float, checked.

    Parameters
    ----------
    sigma : object
        The value given (a number [m]).

    Returns
    -------
    float
        The value of sigma [m].

    Raises
    ------
    ModelError
        In one line, if it is not a finite number >= 0.
    """
    try:
        s = float(sigma)
    except (TypeError, ValueError):
        raise ModelError(f"rough terrain sigma must be a number [m], got {sigma!r}") from None
    if not math.isfinite(s) or s < 0:
        raise ModelError(f"rough terrain sigma must be a finite number >= 0 [m], got {sigma!r}")
    return s


@dataclass(frozen=True)
class RoughTerrainOptions:
    """Monte Carlo of rough-terrain walks.

    A frozen dataclass; its values are checked on construction.

    Attributes
    ----------
    sigma : float
        The terrain's standard deviation [m] (finite, >= 0).
    n_walks : int
        Walks (an integer >= 1) ...
    max_steps : int
        ... of at most ``max_steps`` heel strikes each (the cap; an integer >= 1).
    seed : int
        The seed of the numpy SeedSequence.

    Raises
    ------
    ModelError
        A bad field, in one line naming the field and the value.
    """
    sigma: float
    n_walks: int = 200
    max_steps: int = 1000
    seed: int = 0

    def __post_init__(self):
        check_sigma(self.sigma)
        for name in ("n_walks", "max_steps"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ModelError(f"rough terrain {name} must be an integer >= 1, got {v!r}")


@dataclass
class MFPTResult:
    """Mean first-passage time on rough terrain.

    Attributes
    ----------
    sigma : float
        The terrain's standard deviation [m].
    mean : float
        Completed heel strikes before the failing step.
    stderr : float or None
        Its standard error (Monte Carlo; None for the Markov chain).
    n_walks : int
        Walks (0 for the chain).
    censored : int
        Walks that reached ``max_steps`` without failing (they count as max_steps: then
        ``mean_is_lower_bound``).
    method : str
        "monte_carlo" or "markov_chain".
    max_steps : int or None
        The cap of the Monte Carlo walks (None for the chain).
    failures : dict
        Failure code -> number of walks (for the chain: of failing transitions).
    detail : dict
        Method-specific: the seed and every walk's heel strikes (Monte Carlo); the grid, the
        terrain bins, lambda2 and the metastable mean, the leak and the nodes walked
        (Markov chain).
    """
    sigma: float
    mean: float
    stderr: Optional[float]
    n_walks: int
    censored: int
    method: str
    max_steps: Optional[int] = None
    failures: dict = field(default_factory=dict)
    detail: dict = field(default_factory=dict)

    @property
    def mean_is_lower_bound(self) -> bool:
        """Whether some walks were censored (then ``mean`` is a lower bound)."""
        return self.censored > 0

    def to_dict(self) -> dict:
        """The result as plain values.

        Returns
        -------
        dict
            Keys sigma [m], mean, stderr, n_walks, censored, mean_is_lower_bound, method,
            max_steps, failures and detail (only if not empty).
        """
        return {"sigma": self.sigma, "mean": self.mean, "stderr": self.stderr, "n_walks": self.n_walks,
                "censored": self.censored, "mean_is_lower_bound": self.mean_is_lower_bound,
                "method": self.method, "max_steps": self.max_steps, "failures": dict(self.failures),
                **({"detail": self.detail} if self.detail else {})}


# ----------------------------------------------------------------------------- Monte Carlo
def _walk(task):
    """One rough-terrain walk: (completed heel strikes, failure code or None if censored)."""
    P, x_star, sigma, seed_seq, max_steps = task
    rng = np.random.default_rng(seed_seq)
    x = np.array(x_star, float)
    d = Disturbance()
    for k in range(max_steps):
        e = float(rng.normal(0.0, sigma)) if sigma > 0 else 0.0
        d = d.after(Disturbance(step_down=e))          # the trailing foot on the floor it left
        r = P(x, record=False, disturbance=d)
        if not r.ok:
            return k, r.failure
        x = r.x_end
    return max_steps, None


def mfpt_monte_carlo(P, x_star, options: RoughTerrainOptions, map: Callable = map) -> MFPTResult:
    """Monte Carlo MFPT of the step map ``P`` from its fixed point ``x_star``.

    Walks as in the module description, through ``map``.

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False, disturbance=None) -> StepResult``; picklable where
        ``map`` runs in other processes.
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    options : RoughTerrainOptions
        The walks: sigma [m], n_walks, max_steps, seed.
    map : callable, optional
        ``map(fn, items)``, ordered like the builtin map (e.g. a process pool's).

    Returns
    -------
    MFPTResult
        ``method`` "monte_carlo", with the standard error (the sample standard deviation /
        sqrt(n_walks); NaN for one walk) and the censored walks.
    """
    o = options
    seeds = np.random.SeedSequence(o.seed).spawn(o.n_walks)
    tasks = [(P, np.asarray(x_star, float), float(o.sigma), s, int(o.max_steps)) for s in seeds]
    out = list(map(_walk, tasks))
    steps = np.array([n for n, _ in out], float)
    failures: dict = {}
    for _, code in out:
        if code is not None:
            failures[code] = failures.get(code, 0) + 1
    censored = sum(1 for _, code in out if code is None)
    se = float(steps.std(ddof=1) / math.sqrt(len(steps))) if len(steps) > 1 else float("nan")
    return MFPTResult(sigma=float(o.sigma), mean=float(steps.mean()), stderr=se, n_walks=o.n_walks,
                      censored=censored, method="monte_carlo", max_steps=o.max_steps, failures=failures,
                      detail={"seed": o.seed, "steps": steps.astype(int).tolist()})


# ----------------------------------------------------------------------------- Markov chain
def terrain_bins(sigma: float, n_terrain: int):
    """The terrain bins of the Markov chain.

    Parameters
    ----------
    sigma : float
        The terrain's standard deviation [m].
    n_terrain : int
        Equal-width bins over +-``TAIL`` sigma of N(0, sigma^2).

    Returns
    -------
    e : numpy.ndarray
        The bins' midpoints e_j [m].
    p : numpy.ndarray
        Their probabilities p_j (``sum p_j = 1 - 2 Phi(-TAIL)``).
    """
    from scipy.stats import norm
    edges = np.linspace(-TAIL, TAIL, n_terrain + 1)
    p = np.diff(norm.cdf(edges))
    return 0.5 * (edges[1:] + edges[:-1]) * sigma, p


def _transition(task):
    """The end states of one grid node under every terrain value: (node, [(j, x_end or
    None, failure)])."""
    P, i, x, es = task
    fan = capability(P, "step_levels")
    rs = fan(x, es) if fan is not None else \
        [P(x, record=False, disturbance=Disturbance(step_down=float(e))) for e in es]
    return i, [(j, r.x_end if r.ok else None, None if r.ok else r.failure) for j, r in enumerate(rs)]


def _weights(grid, z):
    """Multilinear interpolation weights of the point z (d,) on the tensor grid (list of d
    sorted 1-D arrays): (flat node indices, weights), or None if z lies outside."""
    idx, frac = [], []
    for g, v in zip(grid, z):
        if not g[0] <= v <= g[-1]:
            return None
        k = min(int(np.searchsorted(g, v, side="right")) - 1, len(g) - 2)
        idx.append(k)
        frac.append((v - g[k]) / (g[k + 1] - g[k]))
    shape = [len(g) for g in grid]
    nodes, weights = [], []
    for corner in range(2 ** len(grid)):
        w, ii = 1.0, []
        for dim in range(len(grid)):
            bit = (corner >> dim) & 1
            w *= frac[dim] if bit else 1.0 - frac[dim]
            ii.append(idx[dim] + bit)
        if w > 0:
            nodes.append(int(np.ravel_multi_index(ii, shape)))
            weights.append(w)
    return nodes, weights


def mfpt_markov_chain(P, x_star, sigma: float, coords: Sequence[str], ranges, resolution,
                      n_terrain: int = 45, complete: Optional[Callable] = None,
                      directions=None, stretch: float = 0.0, map: Callable = map) -> MFPTResult:
    """Markov-chain MFPT on a grid over section coordinates (module description).

    Only the nodes the chain reaches from ``x*`` are walked, in waves: cost (walked nodes) x
    n_terrain steps (a map with the ``step_levels`` capability walks all terrain bins of a
    node in one integration).

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False, disturbance=None) -> StepResult``; picklable where
        ``map`` runs in other processes.
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    sigma : float
        The terrain's standard deviation [m] (checked by :func:`check_sigma`).
    coords : sequence of str
        The gridded section coordinates (names of
        :data:`~exuwalker.walker.params.STATE_NAMES`; with ``directions`` they only name
        them).
    ranges : sequence of tuple of float
        ``(lo, hi)`` per coordinate, offsets from the value of ``x_star`` [rad, rad/s] (they
        must contain 0).
    resolution : sequence of int
        Nodes per coordinate (>= 2).
    n_terrain : int, optional
        Terrain bins (:func:`terrain_bins`).
    complete : callable, optional
        ``complete(x)`` returns the full section state of a node whose gridded entries are
        set (default: the other entries held at those of ``x_star``).
    directions : array_like, optional
        (d, 8): grid along these section directions through ``x_star`` instead, an end state
        mapped to them by least squares (e.g. theta1 - theta2 and theta1 + theta2, whose
        spreads differ by orders).
    stretch : float, optional
        A value c > 0 spaces the nodes of each coordinate as ``sinh(c u) / sinh(c)``, u uniform on
        [-1, 1], scaled to lo (u < 0) and hi (u > 0): fine near ``x*``, coarse in the tails a
        walk visits before it fails (needs lo < 0 < hi). 0: uniform.
    map : callable, optional
        ``map(fn, items)``, ordered like the builtin map (e.g. a process pool's).

    Returns
    -------
    MFPTResult
        ``method`` "markov_chain"; ``detail`` with lambda2, the metastable mean, the leak at
        ``x*`` and the expected ends by leaving the grid, the nodes walked, the waves and the
        transitions (lambda2 NaN and the metastable mean None where ARPACK did not converge).

    Raises
    ------
    ModelError
        A bad sigma, coordinate, ``directions`` shape, number of ranges or resolutions, a
        resolution < 2, a stretched grid without lo < 0 < hi, or a grid that does not contain
        the fixed point.
    """
    sigma = check_sigma(sigma)
    x_star = np.asarray(x_star, float)
    if directions is None:
        V = np.eye(len(x_star))[_coord_indices(coords)]
    else:
        V = np.atleast_2d(np.asarray(directions, float))
        if V.shape != (len(coords), len(x_star)):
            raise ModelError(f"markov chain: directions must have shape ({len(coords)}, {len(x_star)}), got {V.shape}")
    grid = _chain_grid(len(V), ranges, resolution, stretch)
    es, pe = terrain_bins(sigma, n_terrain) if sigma > 0 else (np.zeros(1), np.ones(1))
    w0 = _weights(grid, np.zeros(len(grid)))
    if w0 is None:
        raise ModelError("markov chain: the fixed point lies outside the grid (ranges must contain 0)")
    ch = _explore(P, x_star, V, grid, complete, es, pe, w0, map)
    mean, ends_by_leak, lam = _solve(ch, w0)
    leak = ch["leak"]
    detail = {"coords": list(coords), "ranges": [[float(lo), float(hi)] for lo, hi in ranges],
              "resolution": [int(n) for n in resolution], "stretch": stretch, "n_terrain": int(n_terrain),
              "tail_sigma": TAIL, "lambda2": lam, "metastable_mean": None if math.isnan(lam) else (lam / (1 - lam)) if lam < 1 else float("inf"),
              "leak_at_x_star": float(sum(w * leak[c] for c, w in zip(*w0))), "ends_by_leaving_grid": ends_by_leak,
              "max_leak": float(max(leak.values())), "nodes_walked": len(leak),
              "nodes": int(np.prod([len(g) for g in grid])), "waves": ch["waves"],
              "transitions": len(leak) * len(es), "formula": "mean = w*^T N, (I - Q) N = Q 1"}
    return MFPTResult(sigma=sigma, mean=mean, stderr=None, n_walks=0, censored=0, method="markov_chain",
                      failures=ch["failures"], detail=detail)


def _chain_grid(d, ranges, resolution, stretch) -> list:
    """The chain's node values per coordinate (offsets from x*), checked."""
    if len(ranges) != d or len(resolution) != d:
        raise ModelError(f"markov chain: {d} coordinates need as many ranges and resolutions, got "
                         f"{len(ranges)} and {len(resolution)}")
    for n in resolution:
        if int(n) < 2:
            raise ModelError(f"markov chain: resolution must be >= 2 nodes per coordinate, got {n}")
    if not stretch > 0:
        return [np.linspace(lo, hi, int(n)) for (lo, hi), n in zip(ranges, resolution)]
    if any(not lo < 0 < hi for lo, hi in ranges):
        raise ModelError(f"markov chain: a stretched grid needs lo < 0 < hi, got {list(ranges)}")
    grid = []
    for (lo, hi), n in zip(ranges, resolution):
        u = np.sinh(stretch * np.linspace(-1, 1, int(n))) / math.sinh(stretch)
        grid.append(np.where(u < 0, -lo * u, hi * u))
    return grid


def _explore(P, x_star, V, grid, complete, es, pe, w0, map) -> dict:
    """The transitions of every node the chain reaches from x* (walked in waves through
    ``map``): sparse entries (rows, cols, vals), per node the failure and leak probability."""
    shape = [len(g) for g in grid]
    Vp = np.linalg.pinv(V.T)                 # z = Vp (x - x*)

    def node_state(flat):
        z = np.array([g[k] for g, k in zip(grid, np.unravel_index(flat, shape))])
        x = x_star + V.T @ z
        return complete(x) if complete else x

    ch = {"rows": [], "cols": [], "vals": [], "fail": {}, "leak": {}, "failures": {}, "waves": 0}
    seen = set(w0[0])
    frontier = sorted(seen)
    while frontier:
        ch["waves"] += 1
        new = []
        for i, out in map(_transition, [(P, i, node_state(i), es) for i in frontier]):
            ch["fail"][i] = ch["leak"][i] = 0.0
            for j, x_end, code in out:
                if x_end is None:
                    ch["fail"][i] += pe[j]
                    ch["failures"][code] = ch["failures"].get(code, 0) + 1
                    continue
                wts = _weights(grid, Vp @ (np.asarray(x_end) - x_star))
                if wts is None:
                    ch["leak"][i] += pe[j]
                    continue
                for c, w in zip(*wts):
                    ch["rows"].append(i)
                    ch["cols"].append(c)
                    ch["vals"].append(pe[j] * w)
                    if c not in seen:
                        seen.add(c)
                        new.append(c)
        frontier = sorted(new)
    return ch


def _solve(ch, w0):
    """(mean from x*, probability of ending by leaving the grid, lambda2) of the chain."""
    from scipy import sparse
    from scipy.sparse.linalg import ArpackNoConvergence, eigs, spsolve
    walked = {node: k for k, node in enumerate(sorted(ch["leak"]))}
    n = len(walked)
    Q = sparse.csr_matrix((ch["vals"], ([walked[r] for r in ch["rows"]], [walked[c] for c in ch["cols"]])),
                          shape=(n, n))
    A = sparse.identity(n, format="csc") - Q.tocsc()
    N = np.atleast_1d(spsolve(A, Q @ np.ones(n)))
    lv = np.zeros(n)
    for node, k in walked.items():
        lv[k] = ch["leak"][node]
    Lk = np.atleast_1d(spsolve(A, lv))
    mean = float(sum(w * N[walked[c]] for c, w in zip(*w0)))
    ends_by_leak = float(sum(w * Lk[walked[c]] for c, w in zip(*w0)))
    try:
        lam = float(np.max(np.abs(np.linalg.eigvals(Q.toarray())))) if n <= 400 else \
            float(np.max(np.abs(eigs(Q, k=1, which="LM", return_eigenvectors=False))))
    except ArpackNoConvergence:           # reported as unknown; the solve stands
        lam = float("nan")
    return mean, ends_by_leak, lam


def _coord_indices(coords) -> list:
    out = []
    for c in coords:
        if c not in STATE_NAMES:
            raise ModelError(f"unknown section coordinate {c!r} (one of {', '.join(STATE_NAMES)})")
        out.append(STATE_NAMES.index(c))
    if len(set(out)) != len(out):
        raise ModelError(f"section coordinates must differ, got {', '.join(coords)}")
    return out
