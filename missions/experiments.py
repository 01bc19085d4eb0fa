"""Turn a :class:`~missions.config.MissionConfig` into runs of :func:`guidance.kinematic.run`."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import guidance as g
from guidance.kinematic import Averages, KinematicResult, Phase, run, scatter_positions
from missions.config.kinds import FieldKind
from missions.config.kinematic import MissionConfig, load_mission
from missions.data import MISSIONS_DIR
from missions.progress import FractionBar

# Table I of the paper (avg over 150-500 s of ‖e_s‖ [m], |e_c1|, |e_c2|), TAES formation
PAPER_TABLE_I: dict[FieldKind, tuple[float, float, float]] = {
    FieldKind.GVF: (3.90, 2.00, 2.59),
    FieldKind.DGVF: (0.33, 2.34, 2.69),
    FieldKind.NGVF: (2.23, 1.21, 1.14),
    FieldKind.DNGVF: (0.73, 0.38, 0.19),
}


@dataclass(frozen=True)
class MethodRun:
    """One field's run of a mission and its window averages."""

    field: FieldKind
    result: KinematicResult
    averages: Averages


def mission_path(name: str) -> Path:
    """Path of a bundled mission file (``"ablation-taes"`` -> ``missions/data/ablation-taes.toml``)."""
    return MISSIONS_DIR / f"{name}.toml"


def with_seed(cfg: MissionConfig, seed: int | None) -> MissionConfig:
    if seed is None:
        return cfg
    if seed < 0:
        raise g.ParameterError(f"--seed must be >= 0, got {seed}")
    return replace(cfg, initial=replace(cfg.initial, seed=int(seed)))


def build_phases(cfg: MissionConfig, kind: FieldKind, surface: g.Surface | None = None) -> list[Phase]:
    """One :class:`Phase` per ``[[phase]]`` of the mission, for the field ``kind``."""
    surf = cfg.surface.build() if surface is None else surface
    graph = cfg.build_graph()
    gains = cfg.gains
    out = []
    for ph in cfg.phases:
        fld = g.make_field(
            kind.value, surface=surf, graph=graph, formation=ph.formation, k=gains.k,
            kc=gains.kc, v=ph.v, vc=gains.vc, singular_threshold=gains.singular_threshold,
            normalize=gains.normalize,
        )
        out.append(Phase(ph.start, fld, ph.label))
    return out


def initial_state(cfg: MissionConfig, surface: g.Surface | None = None) -> np.ndarray:
    """``ξ0`` (n, d + m) from the mission's ``[initial]`` table and its seed (deterministic)."""
    surf = cfg.surface.build() if surface is None else surface
    rng = np.random.default_rng(cfg.initial.seed)
    n, m = cfg.robots, cfg.surface.m
    tau = np.broadcast_to(np.asarray(cfg.initial.tau, dtype=float), (n, m)).copy()
    if cfg.initial.tau_spread > 0:
        tau = tau + rng.uniform(-cfg.initial.tau_spread, cfg.initial.tau_spread, size=(n, m))
    return scatter_positions(surf, tau, rng, cfg.initial.position_spread)


def run_mission(
    cfg: MissionConfig,
    kind: FieldKind,
    *,
    surface: g.Surface | None = None,
    progress: Callable[[float], None] | None = None,
    **overrides: object,
) -> MethodRun:
    """Run the mission under field ``kind``; ``overrides`` replace run() options (dt, substeps...;
    ``reference=True`` for the numpy reference path instead of the compiled kernels)."""
    surf = cfg.surface.build() if surface is None else surface
    opts: dict[str, Any] = dict(dt=cfg.dt, scheme=cfg.scheme, integrator=cfg.integrator,
                                   substeps=cfg.substeps)
    opts.update(overrides)
    res = run(initial_state(cfg, surf), build_phases(cfg, kind, surf), cfg.duration,
              progress=progress, **opts)
    return MethodRun(kind, res, res.averages(*cfg.window))


def run_all(
    cfg: MissionConfig,
    fields: tuple[FieldKind, ...] | None = None,
    *,
    show_progress: bool = True,
    **overrides: object,
) -> dict[FieldKind, MethodRun]:
    """Run every field of the mission (or ``fields``), in order, each with a progress bar on a
    terminal unless ``show_progress`` is false."""
    surf = cfg.surface.build()
    out = {}
    for kind in fields or cfg.fields:
        prog = FractionBar(kind.value, quiet=not show_progress)
        out[kind] = run_mission(cfg, kind, surface=surf, progress=prog, **overrides)
    return out


def _init_worker(lock: Any) -> None:
    """In each worker of :func:`run_fields`' pool: one BLAS thread (the runner's 51 × 51
    eigen-decompositions are slower multi-threaded, and the processes already use the cores), and
    one lock shared by the workers' bars."""
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    threadpool_limits(limits=1)  # for the whole life of the worker process
    tqdm.set_lock(lock)


def _worker(cfg: MissionConfig, kind: FieldKind, show_progress: bool, position: int,
            overrides: dict[str, Any]) -> MethodRun:
    prog = FractionBar(kind.value, quiet=not show_progress, position=position)
    return run_mission(cfg, kind, progress=prog, **overrides)


def run_fields(
    cfg: MissionConfig,
    fields: tuple[FieldKind, ...] | None = None,
    *,
    jobs: int = 1,
    show_progress: bool = True,
    **overrides: object,
) -> dict[FieldKind, MethodRun]:
    """Like :func:`run_all`, with the fields spread over ``jobs`` processes when ``jobs > 1``, each
    worker limited to one BLAS thread (see :func:`_init_worker`) and drawing its field's bar on a line
    of its own."""
    kinds = tuple(fields or cfg.fields)
    if jobs <= 1 or len(kinds) == 1:
        return run_all(cfg, kinds, show_progress=show_progress, **overrides)
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(kinds)), mp_context=ctx,
                             initializer=_init_worker, initargs=(ctx.RLock(),)) as pool:
        futures = {k: pool.submit(_worker, cfg, k, show_progress, i, dict(overrides))
                   for i, k in enumerate(kinds)}
        return {k: f.result() for k, f in futures.items()}


def load_bundled(name: str) -> MissionConfig:
    return load_mission(mission_path(name))
