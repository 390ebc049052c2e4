"""What XLA compilation costs a run, and the persistent compilation cache.

:class:`CompileMeter` adds up, while it is active, the compile events that JAX reports
through :mod:`jax.monitoring` (tracing to a jaxpr, lowering to MLIR, the backend compile or
its retrieval from the persistent cache) and counts backend compiles and cache hits and
misses. The host loop (:mod:`jaxfsi.hostloop`) uses it to report ``compile_time_s`` apart
from the stepping time, whatever triggered the compile (the first call of a chunk, a
re-compile after a neighbour-list buffer grew).

:func:`enable_cache` switches on JAX's persistent compilation cache in a directory of the
user's cache (``$JAXFSI_CACHE_DIR``; ``off`` disables it), so that a second run of a scene in
a fresh process loads its compiled programs instead of compiling them again. A directory
that cannot be written turns the cache off with one warning; it never stops a run, and the
results never depend on it.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import threading
import time
import warnings
from pathlib import Path

import jax
import numpy as np

#: the duration events (s) that together make up a compile (JAX names)
COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)
BACKEND_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"
CACHE_HIT_EVENT = "/jax/compilation_cache/cache_hits"
CACHE_MISS_EVENT = "/jax/compilation_cache/cache_misses"

#: the environment variable naming the cache directory (``off``: no persistent cache)
CACHE_ENV = "JAXFSI_CACHE_DIR"


@dataclasses.dataclass
class CompileStats:
    """Compile work seen by a :class:`CompileMeter`: ``seconds`` (tracing + lowering +
    backend compile or cache retrieval, as wall time: events that overlap, such as the trace of
    a jitted function inside the trace of another, count once), ``backend_compiles``
    (programs compiled or loaded from the persistent cache), ``cache_hits`` /
    ``cache_misses`` (persistent cache)."""

    seconds: float = 0.0
    backend_compiles: int = 0
    cache_hits: int = 0
    cache_misses: int = 0
    names: list[str] = dataclasses.field(default_factory=list)  # backend-compiled functions, in order
    #: disjoint (start, end) perf_counter intervals covered by compile events, in order
    spans: list[tuple[float, float]] = dataclasses.field(default_factory=list, repr=False)

    def copy(self) -> CompileStats:
        return dataclasses.replace(self, names=list(self.names), spans=list(self.spans))

    def cover(self, start: float, end: float) -> None:
        """Add the interval [start, end] (s, perf_counter) to ``seconds``, less what earlier
        events already covered (an event is reported when it ends, so earlier spans end no
        later than ``end``; a nested event ends inside the one that holds it)."""
        kept = []
        for s0, e0 in self.spans:
            if e0 < start:
                kept.append((s0, e0))
            else:  # overlaps [start, end]: merge it in
                self.seconds -= e0 - s0
                start, end = min(start, s0), max(end, e0)
        kept.append((start, end))
        self.seconds += end - start
        self.spans = kept

    def __sub__(self, other: CompileStats) -> CompileStats:
        return CompileStats(
            self.seconds - other.seconds,
            self.backend_compiles - other.backend_compiles,
            self.cache_hits - other.cache_hits,
            self.cache_misses - other.cache_misses,
            self.names[len(other.names) :],
            [],
        )


_active: list[CompileStats] = []
_lock = threading.Lock()
_registered = False


def _on_duration(event: str, duration: float, **kwargs) -> None:
    if event not in COMPILE_EVENTS or not _active:
        return
    end = time.perf_counter()
    with _lock:
        for s in _active:
            s.cover(end - duration, end)
            if event == BACKEND_COMPILE_EVENT:
                s.backend_compiles += 1
                s.names.append(str(kwargs.get("fun_name", "?")))


def _on_event(event: str, **kwargs) -> None:
    if not _active or event not in (CACHE_HIT_EVENT, CACHE_MISS_EVENT):
        return
    with _lock:
        for s in _active:
            if event == CACHE_HIT_EVENT:
                s.cache_hits += 1
            else:
                s.cache_misses += 1


def _register() -> None:
    global _registered
    if not _registered:
        jax.monitoring.register_event_duration_secs_listener(_on_duration)
        jax.monitoring.register_event_listener(_on_event)
        _registered = True


class CompileMeter:
    """``with CompileMeter() as m: ...``: ``m.stats`` is the compile work done inside (meters
    nest; each sees everything compiled while it is active)."""

    def __init__(self):
        self.stats = CompileStats()

    def __enter__(self) -> CompileMeter:
        _register()
        with _lock:
            _active.append(self.stats)
        return self

    def __exit__(self, *exc) -> None:
        with _lock:
            for k, s in enumerate(_active):
                if s is self.stats:  # by identity: two meters may hold equal numbers
                    del _active[k]
                    break

    def snapshot(self) -> CompileStats:
        with _lock:
            return self.stats.copy()


def cache_status(stats: CompileStats) -> str:
    """``off`` (no persistent cache), ``hit`` (every program a run needed came from the cache),
    or ``miss`` (at least one was compiled)."""
    if not cache_enabled():
        return "off"
    return "miss" if stats.cache_misses or (stats.backend_compiles > stats.cache_hits) else "hit"


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/jaxfsi/xla``, else ``~/.cache/jaxfsi/xla``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "jaxfsi" / "xla"


def cache_enabled() -> bool:
    """Whether JAX's persistent compilation cache is on in this process."""
    return bool(jax.config.jax_compilation_cache_dir)


def _writable(path: Path) -> str | None:
    """``None`` if ``path`` is (or can be made) a writable directory, else why not."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as err:
        return f"{type(err).__name__}: {err}"
    return None


def enable_cache(directory: str | os.PathLike | None = None, *, enabled: bool = True) -> str:
    """Switch on JAX's persistent compilation cache; returns the directory in use or ``off``.

    ``directory``: the cache directory; default ``$JAXFSI_CACHE_DIR``, else
    :func:`default_cache_dir`. ``JAXFSI_CACHE_DIR=off`` or ``enabled=False`` leaves the cache
    off. A cache that is already on (e.g. ``JAX_COMPILATION_CACHE_DIR``) is kept as it is.
    A directory that cannot be written gives one warning and no cache. Every program is
    cached, however short its compile (the runs' many small start-up programs add up).
    """
    if cache_enabled():
        return str(jax.config.jax_compilation_cache_dir)
    env = os.environ.get(CACHE_ENV, "")
    if not enabled or (directory is None and env.strip().lower() == "off"):
        return "off"
    path = Path(directory or env or default_cache_dir()).expanduser()
    why = _writable(path)
    if why is not None:
        warnings.warn(f"jaxfsi: compilation cache off ({path} cannot be written: {why})", RuntimeWarning, stacklevel=2)
        return "off"
    from jax.experimental.compilation_cache import compilation_cache as cc

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    cc.reset_cache()  # a process that compiled before this call had found no cache
    return str(path)


def constant(value, dtype) -> jax.Array:
    """``value`` (a number, a nested list or a NumPy array) as a device array of ``dtype``,
    with no compile: ``jnp.asarray`` of host data compiles a small program per shape and
    dtype in JAX 0.10.2 (``stage``, ``convert_element_type``), as ``jnp.zeros`` and
    ``jnp.full`` do (``broadcast_in_dim``); ``jax.device_put`` of the NumPy array does not.
    For the constants of a scene build: inside a trace the result is a constant of it. Not
    for values that may be JAX tracers (a differentiated parameter): those stay ``jnp``."""
    return jax.device_put(np.asarray(value, dtype=dtype))
