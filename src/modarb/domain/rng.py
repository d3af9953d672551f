"""The one random-number generator of modarb's compiled core, and its tie-breaking helpers.

Every random draw of the grid world, the trainers, the arbitrators and the rollout engine
comes from a SplitMix64 generator whose whole state is one ``uint64`` held in a
``uint64[1]`` array. The generator is a plain function of that state, so the Gymnasium env
(stepping one trial from Python) and the batched engine (stepping many trials in compiled
code) make exactly the same draws for the same seed.

Streams
-------
A trial seed ``s`` (an integer in ``[0, 2**63)``) gives independent streams through
:func:`stream_state`: stream :data:`STREAM_WORLD` drives the map and the predator, stream
:data:`STREAM_AGENT` drives the arbitrator. Keeping them apart means the predator's draws
do not depend on how many draws an arbitrator makes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53

STREAM_WORLD = 0
"""Stream of a trial seed that draws the random map and the predator's moves."""
STREAM_AGENT = 1
"""Stream of a trial seed that draws the arbitrator's choices (softmax, ties)."""
STREAM_TRAIN = 2
"""Stream of a training seed used by the module trainers."""

MAX_SEED = 2**63 - 1
"""Largest accepted seed."""


@njit(cache=True, inline="always")
def mix64(z: np.uint64) -> np.uint64:
    """SplitMix64's finaliser: a bijective mixing of 64 bits."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True)
def stream_state(seed: int, stream: int) -> np.uint64:
    """The initial generator state of stream ``stream`` of seed ``seed``."""
    return mix64(np.uint64(seed) + mix64(np.uint64(stream) * GOLDEN + GOLDEN))


@njit(cache=True, inline="always")
def next_u64(rng: np.ndarray) -> np.uint64:
    """Advance ``rng`` (``uint64[1]``) and return 64 random bits."""
    z = rng[0] + GOLDEN
    rng[0] = z
    return mix64(z)


@njit(cache=True, inline="always")
def uniform(rng: np.ndarray) -> float:
    """A float uniform on ``[0, 1)`` with 53 random bits."""
    return float(next_u64(rng) >> _S11) * _INV53


@njit(cache=True, inline="always")
def randint(rng: np.ndarray, n: int) -> int:
    """An integer uniform on ``0 .. n-1`` (``n >= 1``)."""
    k = int(uniform(rng) * n)
    return k if k < n else n - 1


@njit(cache=True, inline="always")
def max_count(values: np.ndarray) -> tuple[float, int, int]:
    """``(largest entry, its first index, how many entries equal it)`` of ``values``."""
    n = values.shape[0]
    best = values[0]
    first = 0
    count = 1
    for i in range(1, n):
        v = values[i]
        if v > best:
            best = v
            first = i
            count = 1
        elif v == best:
            count += 1
    return best, first, count


@njit(cache=True)
def argmax_random_tie(values: np.ndarray, rng: np.ndarray) -> int:
    """Index of the largest entry of ``values``; ties broken uniformly at random.

    A draw is made only when two or more entries share the maximum, so a decision with a
    unique best entry consumes no randomness. This is modarb's one tie-breaking rule: the
    predator, the trainers' greedy choices and every arbitrator use it.
    """
    best, first, count = max_count(values)
    if count == 1:
        return first
    k = randint(rng, count)
    n = values.shape[0]
    for i in range(first, n):
        if values[i] == best:
            if k == 0:
                return i
            k -= 1
    return n - 1  # unreachable


TIE_UNIFORM, TIE_COIN = 0, 1
TIE_RULES = ("uniform", "coin")
"""Tie rules of a greedy choice: 'uniform' (:func:`argmax_random_tie`, modarb's) or 'coin'
(:func:`argmax_coin`, the original experiment's)."""


@njit(cache=True)
def argmax_coin(values: np.ndarray, rng: np.ndarray) -> int:
    """Index of the largest entry of ``values`` by the original experiment's sequential
    coin flips (its ``optimalActionSelect``): scanning in order, an entry equal to the best so
    far takes over with probability 1/2. Among ``k`` tied entries the last is taken with
    probability 1/2, the one before with 1/4, ..., the first two with ``2**-(k-1)`` each.

    Draws only when two or more entries tie (``k - 1`` draws), like :func:`argmax_random_tie`.
    """
    best, first, count = max_count(values)
    if count == 1:
        return first
    a = first
    for i in range(first + 1, values.shape[0]):
        if values[i] == best and uniform(rng) >= 0.5:
            a = i
    return a


@njit(cache=True)
def argmax_tie(values: np.ndarray, rng: np.ndarray, rule: int) -> int:
    """Index of the largest entry of ``values``, ties broken by ``rule`` (:data:`TIE_RULES`)."""
    if rule == TIE_COIN:
        return argmax_coin(values, rng)
    return argmax_random_tie(values, rng)


@njit(cache=True, inline="always")
def draw_tied(tied: np.ndarray, rng: np.ndarray, rule: int) -> int:
    """:func:`argmax_tie` of a row whose largest entries are ``tied[1 : 1 + n]`` (``n =
    tied[0] >= 2``, in increasing order; see :func:`greedy_sets`): the same draws and the same
    index, without reading the row. Branch-free but for the draws themselves."""
    n = tied[0]
    if rule == TIE_COIN:
        a = tied[1]
        for j in range(2, n + 1):
            if uniform(rng) >= 0.5:
                a = tied[j]
        return a
    return tied[1 + randint(rng, n)]


def greedy_sets(q: np.ndarray) -> np.ndarray:
    """``int64[..., 5]``: for every row of ``q`` (``[..., 4]``), how many entries equal its
    largest, then their indices in increasing order (-1 after): what :func:`draw_tied`
    reads."""
    q = np.asarray(q, dtype=np.float64)
    top = q == q.max(axis=-1, keepdims=True)
    out = np.full((*q.shape[:-1], 5), -1, dtype=np.int64)
    out[..., 0] = top.sum(axis=-1)
    # Ties first, in increasing index order: a stable sort of "not tied".
    order = np.argsort(~top, axis=-1, kind="stable")
    out[..., 1:] = np.where(np.take_along_axis(top, order, axis=-1), order, -1)
    return np.ascontiguousarray(out)


@njit(cache=True)
def argmax4_tie(v0: float, v1: float, v2: float, v3: float, rng, rule: int, buf) -> int:
    """:func:`argmax_tie` of four values held in registers (``buf``, ``float64[4]``, receives
    them when two or more tie): the same index and the same draws. The maximum and the
    unique case are found without branches, which a greedy decision on varying totals
    would mispredict."""
    m01 = v0 if v0 >= v1 else v1
    m23 = v2 if v2 >= v3 else v3
    best = m01 if m01 >= m23 else m23
    e0 = v0 == best
    e1 = v1 == best
    e2 = v2 == best
    e3 = v3 == best
    if np.int64(e0) + np.int64(e1) + np.int64(e2) + np.int64(e3) == 1:
        return 0 if e0 else (1 if e1 else (2 if e2 else 3))
    buf[0] = v0
    buf[1] = v1
    buf[2] = v2
    buf[3] = v3
    return argmax_tie(buf, rng, rule)


@njit(cache=True, inline="always")
def greedy_action(
    q: np.ndarray, unique: np.ndarray, k: int, row: int, rng: np.ndarray, rule: int
) -> int:
    """``argmax_tie(q[k, row], rng, rule)``, reading the answer from ``unique[k, row]`` (the
    argmax when it is unique, else -1) so that only tied rows are scanned. Same result, same
    draws. ``q`` and ``unique`` stack the classes' tables (``[class, state, action]``)."""
    a = unique[k, row]
    if a >= 0:
        return a
    return argmax_tie(q[k, row], rng, rule)


@njit(cache=True, inline="always")
def softmax4(v0: float, v1: float, v2: float, v3: float, tau: float, rng: np.ndarray) -> int:
    """:func:`sample_softmax` of four values held in registers: the same operations in the
    same order, so the same draw and the same index."""
    mx = v0
    if v1 > mx:
        mx = v1
    if v2 > mx:
        mx = v2
    if v3 > mx:
        mx = v3
    e0 = 1.0 if v0 == mx else np.exp((v0 - mx) / tau)
    e1 = 1.0 if v1 == mx else np.exp((v1 - mx) / tau)
    e2 = 1.0 if v2 == mx else np.exp((v2 - mx) / tau)
    e3 = 1.0 if v3 == mx else np.exp((v3 - mx) / tau)
    total = e0
    total += e1
    total += e2
    total += e3
    u = uniform(rng) * total
    acc = e0
    if u < acc:
        return 0
    acc += e1
    if u < acc:
        return 1
    acc += e2
    if u < acc:
        return 2
    acc += e3
    if u < acc:
        return 3
    if e3 > 0.0:
        return 3
    if e2 > 0.0:
        return 2
    if e1 > 0.0:
        return 1
    if e0 > 0.0:
        return 0
    return 3


@njit(cache=True)
def sample_softmax(values: np.ndarray, tau: float, rng: np.ndarray) -> int:
    """Draw index ``i`` with probability ``exp(values[i]/tau) / sum_j exp(values[j]/tau)``.

    Computed stably (the maximum is subtracted first); one uniform draw per call.
    ``values`` is overwritten with the unnormalised weights (no allocation on the hot path).
    """
    n = values.shape[0]
    mx = values[0]
    for i in range(1, n):
        if values[i] > mx:
            mx = values[i]
    total = 0.0
    for i in range(n):
        x = values[i]
        e = 1.0 if x == mx else np.exp((x - mx) / tau)
        values[i] = e
        total += e
    u = uniform(rng) * total
    acc = 0.0
    for i in range(n):
        acc += values[i]
        if u < acc:
            return i
    # Rounding can leave u == total; the last index with positive weight takes it.
    for i in range(n - 1, -1, -1):
        if values[i] > 0.0:
            return i
    return n - 1


@njit(cache=True)
def greedy_or_softmax(values: np.ndarray, tau: float, rng: np.ndarray, rule: int) -> int:
    """modarb's temperature convention: ``tau == 0`` takes the largest entry (ties by
    ``rule``, :data:`TIE_RULES`), ``tau > 0`` draws from the softmax of ``values / tau``
    (``values`` is then overwritten)."""
    if tau == 0.0:
        return argmax_tie(values, rng, rule)
    return sample_softmax(values, tau, rng)


def new_rng(seed: int, stream: int) -> np.ndarray:
    """A fresh ``uint64[1]`` generator for ``(seed, stream)``, checked from Python."""
    check_seed(seed)
    return np.array([stream_state(seed, stream)], dtype=np.uint64)


def spawn_seeds(root_seed: int, key: tuple[int, ...], n: int = 1) -> np.ndarray:
    """``int64[n]`` seeds in ``[0, 2**63)`` derived from ``root_seed`` and a spawn ``key``:
    the top 63 bits of ``SeedSequence(entropy=root_seed, spawn_key=key).generate_state(n,
    uint64)``. The one derivation of child seeds (sweeps' trial seeds, in-task episodes, the
    optimal-gap study's maps); a seed depends on ``(root_seed, key)`` only.

    >>> int(spawn_seeds(0, (1, 2))[0]) == int(spawn_seeds(0, (1, 2), 3)[0])
    True
    """
    ss = np.random.SeedSequence(entropy=root_seed, spawn_key=key)
    return (ss.generate_state(n, np.uint64) >> np.uint64(1)).astype(np.int64)


# numpy's SeedSequence hashing (numpy/random/bit_generator.pyx, after M. E. O'Neill's
# seed_seq_fe): the constants of its two hash functions and of its mixer, on uint32 words.
_U32 = np.uint32
_SS_INIT_A, _SS_MULT_A = _U32(0x43B0D7E5), _U32(0x931E8875)
_SS_INIT_B, _SS_MULT_B = _U32(0x8B51F9DD), _U32(0x58F38DED)
_SS_MIX_L, _SS_MIX_R = _U32(0xCA01F9DD), _U32(0x4973F715)
_SS_SHIFT = _U32(16)
_SS_POOL = 4


def _u32_words(value: int) -> list[int]:
    """The uint32 words of a non-negative integer, least significant first (0: one word)."""
    words = [value & 0xFFFFFFFF]
    value >>= 32
    while value:
        words.append(value & 0xFFFFFFFF)
        value >>= 32
    return words


def spawn_seeds_many(root_seed: int, keys: np.ndarray) -> np.ndarray:
    """``int64[k]``: ``spawn_seeds(root_seed, tuple(keys[i]))[0]`` for every row of ``keys``
    (``int[k, d]``, entries in ``[0, 2**32)``), computed for all rows at once: numpy's
    SeedSequence pool mixing and state generation, word for word, on columns of uint32
    (tests compare it with :func:`spawn_seeds` on random keys)."""
    keys = np.asarray(keys)
    if keys.ndim != 2 or (keys.size and (keys.min() < 0 or keys.max() > 0xFFFFFFFF)):
        raise ValueError("keys must be a 2-D array of integers in [0, 2**32)")
    k, d = keys.shape
    run = _u32_words(check_seed(root_seed, "root_seed"))
    if d and len(run) < _SS_POOL:
        run += [0] * (_SS_POOL - len(run))
    words = np.empty((k, len(run) + d), _U32)
    words[:, : len(run)] = np.array(run, _U32)
    words[:, len(run) :] = keys.astype(_U32)
    const = [_SS_INIT_A]

    def hashmix(v: np.ndarray) -> np.ndarray:
        v = v ^ const[0]
        const[0] = _U32(const[0] * _SS_MULT_A)
        v = v * const[0]
        return v ^ (v >> _SS_SHIFT)

    def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r = _SS_MIX_L * x - _SS_MIX_R * y
        return r ^ (r >> _SS_SHIFT)

    with np.errstate(over="ignore"):
        zero = np.zeros(k, _U32)
        n_words = words.shape[1]
        pool = [hashmix(words[:, i] if i < n_words else zero) for i in range(_SS_POOL)]
        for src in range(_SS_POOL):
            for dst in range(_SS_POOL):
                if src != dst:
                    pool[dst] = mix(pool[dst], hashmix(pool[src]))
        for src in range(_SS_POOL, n_words):
            for dst in range(_SS_POOL):
                pool[dst] = mix(pool[dst], hashmix(words[:, src]))
        # generate_state(1, uint64): two uint32 words, low first.
        out = []
        hb = _SS_INIT_B
        for i in range(2):
            v = pool[i] ^ hb
            hb = _U32(hb * _SS_MULT_B)
            v = v * hb
            out.append((v ^ (v >> _SS_SHIFT)).astype(np.uint64))
    state = out[0] | (out[1] << np.uint64(32))
    return (state >> np.uint64(1)).astype(np.int64)


def check_seed(seed: object, field: str = "seed") -> int:
    """Return ``seed`` as an int, or raise ``ValueError`` naming ``field``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"{field} must be an integer in [0, 2**63 - 1], got {seed!r}")
    s = int(seed)
    if s < 0 or s > MAX_SEED:
        raise ValueError(f"{field} must be an integer in [0, 2**63 - 1], got {s}")
    return s
