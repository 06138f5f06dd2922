"""
One run of ``smnac bench compute``: what it measures and every section in turn.

:class:`ComputeConfig` says what one run measures (rates, seconds, chains, executors, the
ROS domains); :func:`run_compute` runs the update costs, the offline real-time factor, the
latency of each chain, the lockstep graph and the comparison, and returns the figures as
one JSON-ready dict (a section whose processes fail gets ``{'error': message}``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
import tempfile
import time
from typing import Any, Callable

from smnac_ros.bench.compute.chains import lockstep_rate, measure_chain
from smnac_ros.bench.compute.figures import compare
from smnac_ros.bench.compute.machine import load_average, machine_info
from smnac_ros.bench.compute.offline import offline_rtf, update_costs

__all__ = ['DEFAULT_DOMAIN', 'ComputeConfig', 'run_compute']


#: the first of the three ROS domains the benchmark uses (controllers, bare chain, lockstep)
DEFAULT_DOMAIN = 91


@dataclass
class ComputeConfig:
    """What one run measures; :meth:`quick` is a short run (a smoke test, ~40 s)."""

    #: (rate in Hz, measured seconds) of each latency run
    rates: tuple[tuple[float, float], ...] = ((100.0, 10.0), (1000.0, 5.0))
    #: seconds driven at the rate before measuring (discovery, first messages, JIT of caches)
    warmup: float = 1.0
    #: seconds after the last odometry for its command to come
    grace: float = 1.0
    #: seconds of round trips (one odometry, wait for its command, the next)
    round_trip_seconds: float = 3.0
    #: calls per timing of the update costs
    cost_calls: int = 2000
    #: sim seconds of each offline run, and its control period
    offline_duration: float = 60.0
    offline_period: float = 0.01
    #: sim seconds of the lockstep graph (the demo's 0.1 s period); 0 skips it
    lockstep_duration: float = 60.0
    #: ROS domains: this one (the controllers), +1 (the bare chain), +2 (lockstep)
    domain_id: int = DEFAULT_DOMAIN
    #: which chains the latency runs use (in this order)
    chains: tuple[str, ...] = ('project', 'composed', 'bare', 'bare_events')
    #: the project chain again with each of these ``SMNAC_EXECUTOR`` values (None: every
    #: value of ``smnac_ros.nodes.runner.EXECUTORS`` where the nodes have that choice)
    executors: tuple[str, ...] | None = None
    #: directory of the node processes' logs (None: a temporary one)
    log_dir: Path | None = None

    @classmethod
    def quick(cls, **kwargs: Any) -> ComputeConfig:
        """Return a short run: 3 s at 100 Hz, 2 s at 1 kHz, 20 s of lockstep, one executor."""
        base: dict[str, Any] = {
            'rates': ((100.0, 3.0), (1000.0, 2.0)), 'warmup': 0.5, 'grace': 0.5,
            'round_trip_seconds': 1.0, 'cost_calls': 500, 'offline_duration': 10.0,
            'lockstep_duration': 20.0, 'executors': ()}
        base.update(kwargs)
        return cls(**base)


def run_compute(cfg: ComputeConfig,
                progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """
    Run every section of the benchmark; return its figures (JSON-ready).

    A section whose processes fail gets ``{'error': message}`` and the run goes on.
    """
    from smnac_ros.core.errors import SmnacError

    say = progress or (lambda text: None)
    t0 = time.perf_counter()
    log_root = cfg.log_dir
    tmp = None
    if log_root is None:
        tmp = tempfile.TemporaryDirectory(prefix='smnac_bench_compute_')
        log_root = Path(tmp.name)
    result: dict[str, Any] = {'config': _config_dict(cfg), 'machine': machine_info(),
                              'qos': _qos_text(), 'load_before': load_average()}
    try:
        say('update costs ...')
        result['costs'] = update_costs(cfg.cost_calls)
        say('offline real-time factor ...')
        result['offline'] = offline_rtf(cfg.offline_duration, cfg.offline_period)
        chains: dict[str, Any] = {}
        for label, chain, env in _chain_runs(cfg):
            say(f'latency: {label} at ' + ', '.join(f'{r:g} Hz' for r, _ in cfg.rates)
                + ' ...')
            logs = log_root / label.replace(' ', '_').replace('=', '_')
            try:
                chains[label] = measure_chain(
                    chain, cfg.rates, cfg.domain_id + chain.startswith('bare'), cfg.warmup,
                    cfg.grace, cfg.round_trip_seconds, logs, env=env)
            except SmnacError as exc:
                chains[label] = {'chain': chain, 'env': env,
                                 'error': _with_log(str(exc), logs)}
        result['chains'] = chains
        if cfg.lockstep_duration > 0.0:
            say(f'lockstep: {cfg.lockstep_duration:g} s of sim time ...')
            try:
                result['lockstep'] = lockstep_rate(cfg.domain_id + 2, cfg.lockstep_duration,
                                                   log_root / 'lockstep')
            except SmnacError as exc:
                result['lockstep'] = {'error': _with_log(str(exc), log_root / 'lockstep')}
    finally:
        if tmp is not None:
            tmp.cleanup()
    result['comparison'] = compare(result)
    result['load_after'] = load_average()
    result['wall_time_s'] = time.perf_counter() - t0
    return result


def _qos_text() -> dict[str, str]:
    """Return the QoS of the chains' subscriptions and publishers, as words."""
    from smnac_ros.bench.relay import relay_qos

    def words(q: Any) -> str:
        return (f'{q.reliability.name.lower()}, {q.history.name.lower()} {q.depth}, '
                f'{q.durability.name.lower()}')

    sub, pub = relay_qos()
    return {'subscription': words(sub), 'publisher': words(pub)}


def _chain_runs(cfg: ComputeConfig) -> list[tuple[str, str, dict[str, str]]]:
    """Return (label, chain, environment) of each latency run, project variants included."""
    executors = cfg.executors
    if executors is None:
        from smnac_ros.nodes.runner import EXECUTORS
        executors = EXECUTORS
    runs = []
    for chain in cfg.chains:
        runs.append((chain, chain, {}))
        if chain == 'project':
            runs += [(f'project SMNAC_EXECUTOR={x}', 'project', {'SMNAC_EXECUTOR': x})
                     for x in executors]
    return runs


def _with_log(message: str, log_dir: Path) -> str:
    """Return ``message`` with the last lines of the logs in ``log_dir``."""
    tails = []
    for log in sorted(log_dir.glob('*.log')) if log_dir.is_dir() else []:
        lines = log.read_text(errors='replace').strip().splitlines()
        if lines:
            tails.append(f'{log.stem}: {lines[-1]}')
    return message + (' [' + '; '.join(tails) + ']' if tails else '')


def _config_dict(cfg: ComputeConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d['log_dir'] = None if cfg.log_dir is None else str(cfg.log_dir)
    return d
