"""The kinds of faiss index (:data:`INDEX_KINDS`): what ``auto`` picks each for, its
parameters, how it is built and the search setting that trades speed for recall.

* ``flat``: exact search (``IndexFlatL2``), up to :data:`FLAT_MAX` segments;
* ``hnsw``: a graph (``IndexHNSWFlat``), up to :data:`HNSW_MAX` segments;
* ``ivfpq``: inverted lists of product-quantised codes re-ranked by exact distances
  (``IndexRefineFlat`` over ``IndexIVFPQ``), above that.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.params import Param, table

#: Up to this many segments an ``auto`` index is exact.
FLAT_MAX = 200_000


#: Up to this many segments an ``auto`` index is HNSW; above, IVF-PQ (HNSW holds every
#: vector and its graph in memory: about 0.65 kB per segment).
HNSW_MAX = 2_000_000


def load_faiss(threads: int = 1):
    import faiss

    faiss.omp_set_num_threads(threads)
    return faiss


def _pow2(x: float) -> int:
    return 1 << max(0, round(math.log2(max(x, 1.0))))


def _flat_params(n: int, d: int) -> dict:
    return {}


def _hnsw_params(n: int, d: int) -> dict:
    return {"M": 32, "efConstruction": 80, "efSearch": 64}


def _ivfpq_params(n: int, d: int) -> dict:
    # faiss wants >= 39 training points per list and 2**nbits per sub-quantiser
    nlist = int(max(1, min(_pow2(4 * math.sqrt(n)), 65536, n // 39)))
    nbits = int(max(1, min(8, math.floor(math.log2(max(n / 39, 2))))))
    dsub = 4  # dimensions per sub-quantiser; the input is zero-padded to a multiple
    return {"nlist": nlist, "M": math.ceil(d / dsub), "nbits": nbits, "nprobe": 32, "k_factor": 16}


def _build_flat(faiss, x: np.ndarray, p: dict, seed: int):
    index = faiss.IndexFlatL2(x.shape[1])
    index.add(x)
    return index


def _build_hnsw(faiss, x: np.ndarray, p: dict, seed: int):
    index = faiss.IndexHNSWFlat(x.shape[1], int(p["M"]))
    index.hnsw.efConstruction = int(p["efConstruction"])
    index.add(x)
    index.hnsw.efSearch = int(p["efSearch"])
    return index


def _build_ivfpq(faiss, x: np.ndarray, p: dict, seed: int):
    n, d = x.shape
    m = int(p["M"])
    padded = m * math.ceil(d / m)
    # zero-padding to a multiple of the sub-quantisers leaves every distance as it was
    pad = faiss.RemapDimensionsTransform(d, padded, False)
    ivf = faiss.IndexIVFPQ(faiss.IndexFlatL2(padded), padded, int(p["nlist"]), m, int(p["nbits"]))
    ivf.cp.seed = seed
    ivf.pq.cp.seed = seed
    index = faiss.IndexRefineFlat(faiss.IndexPreTransform(pad, ivf))
    rng = np.random.default_rng(seed)
    sample = min(n, max(64 * int(p["nlist"]), 100_000))
    train = x if sample == n else x[np.sort(rng.choice(n, sample, replace=False))]
    index.train(train)
    index.add(x)
    ivf.nprobe = int(p["nprobe"])
    index.k_factor = float(p["k_factor"])
    return index


def _set_ef_search(index, value: int) -> None:
    index.hnsw.efSearch = value


def _set_nprobe(index, value: int) -> None:
    load_faiss().extract_index_ivf(index).nprobe = value


@dataclass(frozen=True)
class IndexKind:
    """One kind of faiss index: what ``auto`` picks it for, its parameters, how it is
    built, and the search setting that trades speed for recall."""

    name: str
    description: str
    max_segments: float  #: ``auto`` picks the first kind whose maximum is not exceeded
    default_params: Callable[[int, int], dict]  #: (n vectors, d dims) → parameters
    build: Callable[..., object]  #: (faiss, vectors, parameters, seed) → index
    knob: str | None = None  #: the search setting :func:`tune_search` raises
    ceiling: Callable[[dict], int] | None = None  #: parameters → the knob's largest value
    set_knob: Callable[[object, int], None] | None = None
    params: dict[str, Param] = field(default_factory=dict)  #: what may be set, and its range

    def check(self, params: dict, n: int | None = None, d: int | None = None) -> dict:
        """``params`` checked against :attr:`params` (one line naming the parameter and its
        range), and, given the vectors' count ``n`` and dimension ``d``, against what
        faiss can build from them."""
        if params and not self.params:
            raise InputError(f"a {self.name} index takes no parameters, got {', '.join(params)}")
        unknown = [k for k in params if k not in self.params]
        if unknown:
            raise InputError(
                f"{self.name} index parameters are {', '.join(self.params)}; got {', '.join(unknown)}"
            )
        out = {k: self.params[k].check(v) for k, v in params.items()}
        if self.name == "ivfpq" and n is not None and d is not None:
            full = {**self.default_params(n, d), **out}
            for what, value, top in (("nlist", full["nlist"], n), ("M", full["M"], d)):
                if value > top:
                    raise InputError(f"ivfpq {what}={value} is more than the {top} the vectors allow")
            if "nprobe" in out and full["nprobe"] > full["nlist"]:
                raise InputError(f"ivfpq nprobe={full['nprobe']} is more than nlist={full['nlist']}")
        return out


#: The index kinds (``auto`` chooses among them by size, in this order).
INDEX_KINDS: dict[str, IndexKind] = {
    k.name: k
    for k in (
        IndexKind("flat", "exact search (IndexFlatL2)", FLAT_MAX, _flat_params, _build_flat),
        IndexKind(
            "hnsw",
            "graph search (IndexHNSWFlat)",
            HNSW_MAX,
            _hnsw_params,
            _build_hnsw,
            "efSearch",
            lambda p: 1024,
            _set_ef_search,
            table(
                Param("M", 32, "graph neighbours per vector", low=4, high=128, type=int),
                Param("efConstruction", 80, "build effort", low=4, high=4096, type=int),
                Param("efSearch", 64, "search effort", low=1, high=65_536, type=int),
            ),
        ),
        IndexKind(
            "ivfpq",
            "inverted lists of product-quantised codes, re-ranked exactly",
            math.inf,
            _ivfpq_params,
            _build_ivfpq,
            "nprobe",
            lambda p: min(1024, int(p["nlist"])),
            _set_nprobe,
            table(
                Param("nlist", 1024, "inverted lists", low=1, high=65_536, type=int),
                Param("M", 8, "sub-quantisers", low=1, high=512, type=int),
                Param("nbits", 8, "bits per sub-quantiser code", low=1, high=8, type=int),
                Param("nprobe", 32, "lists searched", low=1, high=65_536, type=int),
                Param(
                    "k_factor", 16, "candidates re-ranked per neighbour asked", low=1, high=1024, type=float
                ),
            ),
        ),
    )
}


KINDS: tuple[str, ...] = ("auto", *INDEX_KINDS)


def index_kind(name: str) -> IndexKind:
    if name not in INDEX_KINDS:
        raise ValueError(f"index kind must be one of {', '.join(KINDS)}, got {name!r}")
    return INDEX_KINDS[name]


def choose_kind(n: int) -> str:
    """The ``auto`` index kind for ``n`` segments."""
    return next(k.name for k in INDEX_KINDS.values() if n <= k.max_segments)


def default_params(kind: str, n: int, d: int) -> dict:
    """Build and search parameters of an index ``kind`` for ``n`` vectors of ``d`` dims."""
    return index_kind(kind).default_params(n, d)


def build_index(vectors: np.ndarray, kind: str = "auto", seed: int = 0, **params):
    """A faiss index over standardised ``vectors`` (n, d) float32.

    ``kind`` is one of :data:`KINDS`; ``params`` override :func:`default_params`
    (``M``, ``efConstruction``, ``efSearch`` for HNSW; ``nlist``, ``M``, ``nbits``,
    ``nprobe``, ``k_factor`` for IVF-PQ). Built on every core, searched on one.
    Returns (index, kind, params).
    """
    faiss = load_faiss(os.cpu_count() or 1)
    try:
        x = np.ascontiguousarray(vectors, dtype=np.float32)
        n, d = x.shape
        spec = index_kind(choose_kind(n) if kind == "auto" else kind)
        full = {**spec.default_params(n, d), **spec.check(params, n, d)}
        return spec.build(faiss, x, full, seed), spec.name, full
    finally:
        faiss.omp_set_num_threads(1)


def parse_params(items: list[str], kind: str = "auto") -> dict:
    """``NAME=VALUE`` items (``mocapdb index --param``) as a dict of numbers, checked
    against ``kind``'s parameters unless ``kind`` is ``auto`` (then they are checked
    against the kind chosen, when it is built)."""
    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"index parameters look like efSearch=128, got {item!r}")
        try:
            out[key] = (
                float(value) if any(c in value for c in ".eE") or value in ("inf", "nan") else int(value)
            )
        except ValueError:
            raise InputError(f"index parameter {key}: {value!r} is not a number") from None
    return out if kind == "auto" else index_kind(kind).check(out)


def deserialize_index(data: bytes):
    """A faiss index from the bytes of its file."""
    return load_faiss().deserialize_index(np.frombuffer(data, dtype=np.uint8))


def read_index(path: str | Path, mmap: bool = False):
    """A faiss index from ``path``; ``mmap`` maps its stored vectors read-only instead
    of reading them into memory."""
    faiss = load_faiss()
    flags = (faiss.IO_FLAG_MMAP_IFC | faiss.IO_FLAG_READ_ONLY) if mmap else 0
    return faiss.read_index(str(path), flags)
