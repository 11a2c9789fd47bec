"""Parameter sweeps: grids over planner parameters x scenarios x distances, as a tidy table.

Each cell (one parameter combination, scenario and distance) is planned once per output
folder. Its result goes to ``cells.jsonl``, an append-only log: one complete line per cell,
written with a single ``write`` call, carrying a checksum and the cell's key. The key is a
hash of everything that determines the result: the scenario's content (not just its name),
the distance, the seed, every planner parameter (``threads`` apart: it does not change the
plan), and the code's identity (:func:`code_identity`: the package version, a hash of the
planning code and its data files, and the versions of jax, numpy, scipy and open3d). A
resumed sweep reuses the records whose key matches; a record that is torn (a sweep killed
mid-write), fails its checksum or lacks a field of the schema is never read as a result,
and a torn last line is cut off before anything is appended. ``sweep.csv`` is the table
of the current sweep's cells in cell order, with a ``reused`` column (the cell came from
the log) and the cell's key; it is replaced atomically as cells finish. A sweep holds a lock
on the folder (``.sweep.lock``): a second sweep into the same folder waits for the first
(or, with ``wait=False``, refuses), then reuses what the first planned. Repeated grid values
(``2`` and ``2.0``) are one value.

Parameters that a sweep varies are host-side (prune_thresh, prune_period) or traced in the
kernels (max_cand_dist, IK tolerance), so the cells of one scene share compiled kernels;
``frontier`` and ``lam`` change shapes or the support cloud and compile once per value.

The local backend plans ``workers`` cells at a time in threads (default: two per CPU core):
a search spends most of its time in XLA kernels, which release the GIL, so the cells of a
sweep overlap, and with two searches per core one's host work and kernel launches overlap
another's kernels (on 2 cores, 4 threads plan more cells per second than 2, and 8 no more
than 4: docs/measurements.md, "Figures moved from the code"). Every cell's plan is the same
as alone; its timings are wall time shared with the other cells in flight. Cells planned side
by side (in threads, or as Ray tasks) do not split their frontiers over threads as well:
``threads=1``, unless the grid varies it or ``base`` gives it a value other than 0.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import io
import itertools
import json
import math
import os
import sys
import time
import zlib
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from afford_jax._errors import BadInput
from afford_jax.planner import PlannerParams, plan_scenario_in, scenario_environment
from afford_jax.scene import load_scenario

RESULT_COLUMNS = (
    "found",
    "reason",
    "log10_prob",
    "poses",
    "hand_contacts",
    "iterations",
    "validations",
    "expansion_ms",
    "planning_s",
    "compile_s",
)
LOG_NAME = "cells.jsonl"
TABLE_NAME = "sweep.csv"
LOCK_NAME = ".sweep.lock"
RECORD_SCHEMA = "afford_jax.sweep_cell/1"
_NOT_IN_KEY = ("threads",)  # does not change a cell's plan (PlannerParams.threads)
_PACKAGE = Path(__file__).resolve().parent.parent


class SweepBusy(BadInput):
    """Another sweep holds the output folder's lock (raised with ``wait=False``)."""


def plan_cell(name: str, distance: float, values: dict, seed: int, base: dict) -> dict:
    """Plan one cell; a plain function of picklable arguments, so a Ray worker can run it too."""
    params = PlannerParams(**base).replace(**values)
    sc = load_scenario(name)
    env = scenario_environment(
        name, seed, params.lam, params.index_cell_size, params.field_cell, robot=params.robot
    )
    plan = plan_scenario_in(env, sc, distance, params)
    s = plan.stats
    return {
        "scenario": name,
        "distance_m": distance,
        **values,
        "found": plan.found,
        "reason": plan.reason,
        "log10_prob": plan.log10_prob,
        "poses": len(plan.poses),
        "hand_contacts": plan.hand_contacts,
        "iterations": s.get("iterations"),
        "validations": s.get("validations"),
        "expansion_ms": s.get("expansion_ms_mean"),
        "planning_s": s.get("planning_s"),
        "compile_s": s.get("compile_s"),
    }


@functools.lru_cache(maxsize=1)
def code_identity() -> str:
    """The planning code's identity: version, a hash of its sources and data, library versions.

    Covers every module of the package but the command line, the reports other than this
    sweep and the benchmarks, and the data files (pose model, affordance parameters, robot
    profiles, shipped scenarios).
    """
    import importlib.metadata

    import afford_jax

    h = hashlib.sha256()
    skip = ("bench/", "report/", "cli.py", "_errors.py")
    files = sorted(
        f
        for f in _PACKAGE.rglob("*")
        if f.is_file()
        and f.suffix in (".py", ".yaml", ".arpa", ".txt", ".json", ".npz", ".npy")
        and "__pycache__" not in f.parts
    )
    for f in files:
        rel = f.relative_to(_PACKAGE).as_posix()
        if rel.startswith(skip) and rel != "report/_sweep.py":
            continue
        h.update(rel.encode() + b"\0" + f.read_bytes() + b"\0")
    versions = []
    for dist in ("jax", "jaxlib", "numpy", "scipy", "open3d-cpu", "open3d"):
        try:
            versions.append(f"{dist}={importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            pass
    h.update(",".join(versions).encode())
    return f"{afford_jax.__version__}+{h.hexdigest()[:16]}"


def scenario_hash(scenario) -> str:
    """sha256 of a scenario's validated content (whitespace and key order do not count)."""
    text = json.dumps(scenario.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_jsonable)


def _jsonable(v):
    import numpy as np

    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(f"not JSON serialisable: {type(v)}")


def cell_key(cell: dict) -> str:
    """The key of a cell description (scenario, its hash, distance, seed, params, code)."""
    return hashlib.sha256(_canonical(cell).encode()).hexdigest()[:24]


def _record_line(key: str, cell: dict, row: dict) -> bytes:
    body = {"schema": RECORD_SCHEMA, "key": key, "cell": cell, "row": row}
    text = _canonical(body)
    return (text[:-1] + f',"crc":{zlib.crc32(text.encode())}}}\n').encode()


def _parse_record(line: bytes) -> dict | None:
    """The record of one complete log line, or None when it is not a valid record."""
    try:
        rec = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(rec, dict) or rec.get("schema") != RECORD_SCHEMA:
        return None
    crc = rec.pop("crc", None)
    if crc != zlib.crc32(_canonical(rec).encode()):
        return None
    row, cell = rec.get("row"), rec.get("cell")
    if not isinstance(row, dict) or not isinstance(cell, dict):
        return None
    if any(c not in row for c in ("scenario", "distance_m", *RESULT_COLUMNS)):
        return None
    if rec.get("key") != cell_key(cell):
        return None
    return rec


def read_log(path: str | Path, repair: bool = False) -> tuple[dict[str, dict], dict]:
    """Records of a sweep log by key (the first of each key), and what was skipped.

    Returns ``(records, info)`` with ``info = {"torn": bytes of a torn last line,
    "invalid": lines that are not valid records, "duplicates": repeated keys}``. With
    ``repair`` a torn last line is cut off the file (call it only under the folder's lock).
    """
    path = Path(path)
    info = {"torn": 0, "invalid": 0, "duplicates": 0}
    if not path.exists():
        return {}, info
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        info["torn"] = len(data) - end
        if repair:
            os.truncate(path, end)
    records: dict[str, dict] = {}
    for line in data[:end].splitlines():
        if not line.strip():
            continue
        rec = _parse_record(line)
        if rec is None:
            info["invalid"] += 1
        elif rec["key"] in records:
            info["duplicates"] += 1
        else:
            records[rec["key"]] = rec
    return records, info


class _FolderLock:
    """An exclusive lock on a sweep's output folder (``fcntl.flock`` on ``.sweep.lock``)."""

    def __init__(self, folder: Path, wait: bool):
        import fcntl

        self.path = folder / LOCK_NAME
        self.fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self.fd, 64, 0).decode(errors="replace").strip() or "?"
            if not wait:
                os.close(self.fd)
                raise SweepBusy(
                    f"another sweep (pid {holder}) is writing into {str(folder)!r}; "
                    "wait for it or give another --out"
                ) from None
            print(
                f"sweep: another sweep (pid {holder}) is writing into {str(folder)!r}; "
                "waiting for it to finish, then its cells are reused",
                file=sys.stderr,
                flush=True,
            )
            fcntl.flock(self.fd, fcntl.LOCK_EX)
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)

    def release(self) -> None:
        import fcntl

        if self.fd is not None:
            os.ftruncate(self.fd, 0)
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


def _append(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:  # a regular file takes it in one call; loop in case it does not
        n = os.write(fd, view)
        view = view[n:]


def _write_table(path: Path, rows: list[dict | None], columns: list[str]) -> None:
    """``rows`` (the finished ones, in cell order) as CSV, replacing ``path`` atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        if r is not None:
            w.writerow(r)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)


def _normalise(values, typ, what: str) -> list:
    """Values cast to ``typ``, repeats removed (first kept, in order)."""
    out = []
    for v in values:
        try:
            if typ is int and isinstance(v, float) and not v.is_integer():
                raise ValueError  # int(2.5) would be 2
            cast = typ(v)
        except (TypeError, ValueError):
            raise ValueError(f"{what}: {v!r} is not a valid {typ.__name__}") from None
        if isinstance(cast, float) and not math.isfinite(cast):
            raise ValueError(f"{what}: {v!r} is not a finite number")
        if cast not in out:
            out.append(cast)
    if not out:
        raise ValueError(f"{what}: no values given")
    return out


def _field_types() -> dict[str, type]:
    return {f.name: type(f.default) for f in dataclasses.fields(PlannerParams)}


def _ray_results(todo: list, seed: int, base: dict, address: str | None):
    """Yield (position, row) as Ray finishes the cells; starts a local Ray without ``address``."""
    import ray

    from afford_jax._jax_setup import configured

    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    # The workers take this process's JAX settings: afford_jax.configure() if it ran here.
    remote = ray.remote(_configured_plan_cell if configured() else plan_cell)
    pending = {remote.remote(name, d, values, seed, base): i for i, (name, _, d, values) in todo}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            yield pending.pop(ref), ray.get(ref)


def _configured_plan_cell(*args) -> dict:
    """:func:`plan_cell` after :func:`afford_jax.configure` (in a Ray worker process)."""
    from afford_jax import configure

    configure()
    return plan_cell(*args)


def default_workers() -> int:
    """Cells a local sweep plans at a time by default: two per CPU core (module docstring)."""
    return 2 * (os.cpu_count() or 1)


def sweep(
    grid: dict[str, list],
    scenarios: list[str],
    distances: list[float] | None = None,
    out_dir: str | Path | None = None,
    seed: int = 0,
    progress: bool = False,
    base: PlannerParams | None = None,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    wait: bool = True,
    report: dict | None = None,
):
    """Plan every cell of ``grid`` (PlannerParams field -> values) x scenarios x distances.

    Returns the rows (dicts) in cell order, each with ``reused`` (taken from the folder's
    log) and ``cell_key``. With ``out_dir`` the cells go to its log and table (module
    docstring): cells already in the log with the same key are not planned again, and
    ``wait`` says whether to wait for another sweep that holds the folder (else
    :class:`SweepBusy`). ``report``, a dict, receives what the log held (``reused``,
    ``planned``, ``torn``, ``invalid``, ``duplicates``).
    ``backend="ray"`` runs the cells as Ray tasks (on the cluster at ``address``, or a local
    Ray started here); the default ``"local"`` needs no Ray and plans ``workers`` cells at
    a time in threads (default: twice the number of CPU cores; 1 plans them one after
    another).
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"unknown sweep backend {backend!r}; available: local, ray")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    base = base or PlannerParams()
    types = _field_types()
    unknown = sorted(set(grid) - set(types))
    if unknown:
        raise ValueError(f"unknown planner parameter(s) {unknown}")
    grid = {f: _normalise(v, types[f], f"grid {f}") for f, v in grid.items()}
    fields = list(grid)
    base.replace(**{f: grid[f][0] for f in fields})  # invalid values fail before any planning
    scenarios = _normalise(scenarios, str, "scenarios")
    if distances is not None:
        distances = _normalise(distances, float, "distances")
    key_names = ["scenario", "distance_m", *fields]
    base_dict = base.to_dict()
    cells = []
    for name in scenarios:
        sc = load_scenario(name)
        sc_hash = scenario_hash(sc)
        for d in sc.distances if distances is None else distances:
            for combo in itertools.product(*(grid[f] for f in fields)):
                values = dict(zip(fields, combo, strict=True))
                params = PlannerParams(**base_dict).replace(**values).to_dict()
                desc = {
                    "scenario": name,
                    "scenario_sha256": sc_hash,
                    "distance_m": float(d),
                    "seed": int(seed),
                    "params": {k: v for k, v in params.items() if k not in _NOT_IN_KEY},
                    "code": code_identity(),
                }
                cells.append((name, sc, float(d), values, desc, cell_key(desc)))
    rows: list[dict | None] = [None] * len(cells)
    folder = lock = None
    done: dict[str, dict] = {}
    info = {"torn": 0, "invalid": 0, "duplicates": 0}
    if out_dir is not None:
        folder = Path(out_dir)
        if folder.exists() and not folder.is_dir():
            raise BadInput(f"sweep output {str(folder)!r} is a file; give a folder")
        folder.mkdir(parents=True, exist_ok=True)
        lock = _FolderLock(folder, wait)
    try:
        if folder is not None:
            done, info = read_log(folder / LOG_NAME, repair=True)
            _keep_old_table(folder)
            if info["torn"] or info["invalid"]:
                print(
                    f"sweep: {folder / LOG_NAME}: discarded "
                    + ", ".join(
                        t
                        for t in (
                            f"a torn last line ({info['torn']} bytes)" if info["torn"] else "",
                            f"{info['invalid']} invalid record(s)" if info["invalid"] else "",
                        )
                        if t
                    )
                    + "; those cells are planned again",
                    file=sys.stderr,
                )
        return _run(
            cells, rows, done, folder, key_names, seed, base_dict, grid, backend, address,
            workers, progress, info, report,
        )  # fmt: skip
    finally:
        if lock is not None:
            lock.release()


def _keep_old_table(folder: Path) -> None:
    """A ``sweep.csv`` from before the log existed is kept aside, not overwritten; tables
    half-written by a killed sweep are removed (called under the folder's lock)."""
    for tmp in folder.glob(f".{TABLE_NAME}.*.tmp"):
        tmp.unlink(missing_ok=True)
    table = folder / TABLE_NAME
    if table.exists() and not (folder / LOG_NAME).exists():
        with table.open() as f:
            header = f.readline()
        if "cell_key" not in header:
            aside = folder / f"{TABLE_NAME}.old"
            os.replace(table, aside)
            print(
                f"sweep: {table} has no cell keys (an older sweep); kept as {aside}, "
                "its cells are planned again",
                file=sys.stderr,
            )


def _run(cells, rows, done, folder, key_names, seed, base_dict, grid, backend, address,
         workers, progress, info, report):  # fmt: skip
    columns = [*key_names, "seed", *RESULT_COLUMNS, "reused", "cell_key"]
    todo = []
    for i, (name, sc, d, values, _, key) in enumerate(cells):
        if key in done:
            rows[i] = {**done[key]["row"], "seed": seed, "reused": True, "cell_key": key}
        else:
            todo.append((i, (name, sc, d, values)))
    if report is not None:
        report.update(info, reused=len(cells) - len(todo), planned=len(todo))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), desc="sweep", unit="cell")
        bar.update(len(cells) - len(todo))
    parallel = backend == "ray" or (workers > 1 and len(todo) > 1)
    if parallel and "threads" not in grid and base_dict["threads"] == 0:
        # The cells already share the cores: a cell's frontier is not split further.
        base_dict = {**base_dict, "threads": 1}
    pool = None
    if not todo:
        results = iter(())
    elif backend == "ray":
        results = _ray_results(todo, seed, base_dict, address)
    elif not parallel:
        results = (
            (i, plan_cell(name, d, values, seed, base_dict)) for i, (name, _, d, values) in todo
        )
    else:
        results, pool = _threaded_results(todo, seed, base_dict, workers)
    log = table = None
    fd = None
    last_table = 0.0
    if folder is not None:
        log, table = folder / LOG_NAME, folder / TABLE_NAME
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        _write_table(table, rows, columns)
    try:
        for i, row in results:
            _, _, _, _, desc, key = cells[i]
            row = json.loads(_canonical(row))  # the types a resumed sweep reads back
            if fd is not None:
                _append(fd, _record_line(key, desc, row))  # one complete line, one write
            rows[i] = {**row, "seed": seed, "reused": False, "cell_key": key}
            if table is not None and time.monotonic() - last_table > 1.0:
                _write_table(table, rows, columns)
                last_table = time.monotonic()
            if bar is not None:
                bar.update(1)
        if table is not None:
            _write_table(table, rows, columns)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        if fd is not None:
            os.close(fd)
        if bar is not None:
            bar.close()
    return rows


def _threaded_results(todo: list, seed: int, base: dict, workers: int):
    """(generator of (position, row) as cells finish, the pool): ``workers`` cells in flight."""
    # Perceive each scene once, here, before the threads ask for it (the cache does not lock).
    scenes = set()
    for _, (name, _, _, values) in todo:
        params = PlannerParams(**base).replace(**values)
        scenes.add((name, params.lam, params.index_cell_size, params.field_cell, params.robot))
    for name, lam, cell_size, field_cell, robot in sorted(scenes):
        scenario_environment(name, seed, lam, cell_size, field_cell, robot=robot)
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sweep")
    futures = {
        pool.submit(plan_cell, name, d, values, seed, base): i for i, (name, _, d, values) in todo
    }

    def results():
        for fut in as_completed(futures):
            yield futures[fut], fut.result()

    return results(), pool


def heatmaps(rows: list[dict], x: str, y: str, out_dir: str | Path) -> list[Path]:
    """Heatmaps of mean planning time and found rate over the (x, y) grid, as PNGs."""
    import matplotlib.pyplot as plt
    import numpy as np

    xs = sorted({float(r[x]) for r in rows})
    ys = sorted({float(r[y]) for r in rows})
    out = []
    for metric, title in (("planning_s", "mean planning time [s]"), ("found", "found rate")):
        m = np.full((len(ys), len(xs)), np.nan)
        for i, yv in enumerate(ys):
            for j, xv in enumerate(xs):
                cell = [r for r in rows if float(r[x]) == xv and float(r[y]) == yv]
                vals = [
                    float(str(r[metric]) == "True") if metric == "found" else float(r[metric])
                    for r in cell
                ]
                if vals:
                    m[i, j] = float(np.mean(vals))
        fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3, 0.8 * len(ys) + 2))
        im = ax.imshow(m, origin="lower", cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        for i in range(len(ys)):
            for j in range(len(xs)):
                ax.text(j, i, f"{m[i, j]:.2g}", ha="center", va="center", color="w", fontsize=8)
        fig.colorbar(im, ax=ax, label=title)
        ax.set_title(title)
        fig.tight_layout()
        p = Path(out_dir) / f"heatmap_{metric}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        out.append(p)
    return out
