"""
The chaos bench's verdicts: each fault judged from the recorded samples, then per kind.

Everything here works on plain numbers (no rclpy): what :mod:`smnac_ros.bench.chaos.run`
recorded (:class:`Recording`: commands, tracking errors, SMNAC state rows, and per fault a
:class:`FaultRecord`) goes into :func:`judge_fault` and :func:`summarise`, and
:func:`format_report` makes the Markdown table.

**Recovered** (:class:`Rules`): within ``within[kind]`` s of the end of the fault (a restart
launched, SIGCONT sent, the last bad message sent, the parameter put back, the service
answered) the distance of point h from its reference is below ``bound`` for ``hold`` s in a
row, commands keep coming over that span and every one of them is within max_linear_speed /
max_angular_speed. The recovery time is from the end of the fault to the start of that span
(0 when the fault never pushed the error out of the bound). After a kill the span counts only
from when the restarted process is seen working (its first state row, velocity reference or
reference: the restart time), since the error takes a moment to grow after a kill.

**Full-scale answer**: a command at a limit (``|u| >= max_linear_speed`` or ``|omega| >=
max_angular_speed``, to a relative ``at_limit`` tolerance) within ``answer_window`` s after
one bad message when no command of the second before it was at a limit.

**Refused** (bad messages): every node that subscribes to the topic counted at least as many
rejected inputs (its ``rejected_*`` counters on /diagnostics) as bad messages were sent. A
velocity reference beyond the limits but plausible (:data:`EXEMPT`) is neither: it must be
clipped (and counts for "limits held").

**Learned state kept** (a kill of smnac_controller): ``|delta g^|`` (largest of the two
channels) and ``|delta |W||`` between the state file saved just before the kill and the first
state row of the restarted process (restarted with ``adapt: false``, set true as soon as
that row has come: a row is published after its sample's update, so an adapting first update
would hide what was loaded). **Learning jump** (a stall or a kill): the largest
``|delta g^|`` and ``|delta |W||`` over the first second of driving after it (from the first
non-zero command after the end of the fault), against the last state row before that second
(the first update of that second may be the one that moves g^ most);
and, the robot's true ``g = (1 / theta1, 1 / theta2)`` known (``Recording.true_g``), how much
further from it g^ went in that second (the largest growth of ``|g^_i - g_i|``, or, past the
truth, the distance beyond it less the estimator's settled error, :func:`settled_error`):
the catch-up after an outage excites the robot more than steady tracking does, and a g^ that
moves towards the truth then is learning, one that moves away from it, or past it by more than
the least squares is off at rest plus a share (``Rules.overshoot``) of the distance it came
from, is the jump.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import asdict, dataclass, field
import math
from statistics import median
from typing import Any, Sequence

from smnac_ros.bench.chaos.schedule import BAD_INPUTS, Fault, KINDS

__all__ = ['EXEMPT', 'FaultRecord', 'FaultVerdict', 'FAR_STAMPS', 'Recording', 'Rules',
           'SUBSCRIBERS', 'format_report', 'judge_fault', 'judge_run', 'recovered_at',
           'settled_error', 'summarise']

#: the bad-message variants that carry a far stamp
FAR_STAMPS = ('stamp_zero', 'stamp_future')
#: bad messages that are not implausible: a command at the limits answers them by design
EXEMPT = ('beyond_limits',)
#: which nodes must reject a bad message of each kind
SUBSCRIBERS = {'bad_odometry': ('kinematic_controller', 'smnac_controller'),
               'bad_velocity_reference': ('smnac_controller',),
               'bad_reference': ('kinematic_controller',)}


@dataclass(frozen=True)
class Rules:
    """What counts as recovered, as a full-scale answer (see the module docstring)."""

    #: distance error of point h (m) ...
    bound: float = 0.05
    #: ... held below it this long (s)
    hold: float = 1.0
    #: within this long after the end of the fault (s), by kind
    within: dict[str, float] = field(default_factory=lambda: {
        'kill': 40.0, 'stall': 25.0, 'bad_odometry': 15.0, 'bad_velocity_reference': 15.0,
        'bad_reference': 15.0, 'sw1': 15.0, 'reset': 15.0, 'save_state': 15.0,
        'param_valid': 15.0, 'param_invalid': 15.0})
    #: a command this soon after a bad message answers it (s)
    answer_window: float = 0.3
    #: relative tolerance of "at a limit"
    at_limit: float = 1e-3
    #: a command above this (m/s, rad/s) is driving (the learning-jump window starts there)
    driving: tuple[float, float] = (0.02, 0.05)
    #: the learning-jump window (s)
    jump_window: float = 1.0
    #: past the truth, the share of its travel g^ may overshoot by in that window (_away)
    overshoot: float = 0.15


@dataclass
class FaultRecord:
    """What the runner did for one fault and when (wall seconds, ``time.time()``)."""

    fault: Fault
    t_start: float
    t_end: float
    #: when the runner stopped watching it (the next fault's quiet starts here)
    t_watch_end: float
    #: when each bad message was sent
    sent: list[float] = field(default_factory=list)
    #: a parameter change or a service call: did the node accept it, and what it said
    accepted: bool | None = None
    answer: str = ''
    #: a kill of smnac_controller: (g^1, g^2, |W|) in the state file saved before the kill
    saved: tuple[float, float, float] | None = None
    #: bad messages: the rejected_* counters of each subscribing node before and after
    rejected_before: dict[str, int] = field(default_factory=dict)
    rejected_after: dict[str, int] = field(default_factory=dict)
    #: a kill: when the restarted process was seen working (its first state row, velocity
    #: reference or reference); its learning on from ``t_learn`` (restarted frozen until its
    #: first state row shows what it loaded)
    t_back: float | None = None
    t_learn: float | None = None
    #: processes that exited on their own while it was watched
    died: list[str] = field(default_factory=list)
    #: anything the runner could not do (a service that did not answer, ...)
    error: str = ''


@dataclass
class Recording:
    """Everything the monitor received, on the wall clock (s), and the run's faults."""

    limits: tuple[float, float]
    #: (receive time, u, omega) of every cmd_vel
    cmds: list[tuple[float, float, float]] = field(default_factory=list)
    #: (stamp, distance error of point h) from every ground-truth message
    errors: list[tuple[float, float]] = field(default_factory=list)
    #: (receive time, g^1, g^2, |W|) of every smnac_controller/state row
    states: list[tuple[float, float, float, float]] = field(default_factory=list)
    faults: list[FaultRecord] = field(default_factory=list)
    #: processes that exited on their own, with their exit code
    exits: dict[str, int] = field(default_factory=dict)
    t_begin: float = 0.0
    t_finish: float = 0.0
    #: the robot's true g = (1 / theta1, 1 / theta2), when known (the sim's theta)
    true_g: tuple[float, float] | None = None


@dataclass
class FaultVerdict:
    """The judgement of one fault."""

    index: int
    kind: str
    what: str
    recovered: bool
    recovery_s: float | None
    max_step: tuple[float, float]
    beyond_limits: int
    commands: int
    bad_messages: int = 0
    full_scale: int = 0
    refused: bool | None = None
    refused_plain: bool | None = None
    rejections: dict[str, int] = field(default_factory=dict)
    far_stamps: bool = False
    accepted: bool | None = None
    as_expected: bool | None = None
    kept: tuple[float, float] | None = None
    restart_s: float | None = None
    jump: tuple[float, float] | None = None
    #: how much further from the true g g^ went in the jump window (max over the channels)
    away: float | None = None
    died: list[str] = field(default_factory=list)
    error: str = ''


def _away(g: float, g0: float, truth: float, band: float = 0.0,
          overshoot: float = 0.0) -> float:
    """
    Return how much further from ``truth`` g^ is at ``g`` than at ``g0``.

    Past the truth, how far beyond it, less ``band`` (the estimator's own settled error: an
    estimate that lands on the other side of the truth within it has converged, not jumped)
    and less ``overshoot`` times the distance it came from (``|g0 - truth|``: a least squares
    that travels far on the short memory of a catch-up overshoots by a share of its travel).
    """
    if (g - truth) * (g0 - truth) < 0.0:
        return max(abs(g - truth) - band - overshoot * abs(g0 - truth), 0.0)
    return abs(g - truth) - abs(g0 - truth)


def settled_error(rec: Recording) -> tuple[float, float]:
    """
    Return the median ``|g^_i - g_i|`` of the last quarter of ``rec``'s state rows, per channel.

    How close to the robot's true g (``rec.true_g``) the least squares settles in this run:
    the noise and the data bias it by that much with no outage at all. (0, 0) without a truth
    or rows.
    """
    if rec.true_g is None or not rec.states:
        return 0.0, 0.0
    tail = rec.states[len(rec.states) - max(len(rec.states) // 4, 1):]
    return tuple(float(median(abs(r[1 + i] - rec.true_g[i]) for r in tail))
                 for i in range(2))  # type: ignore[return-value]


def _between(times: Sequence[float], t0: float, t1: float) -> tuple[int, int]:
    return bisect_left(times, t0), bisect_right(times, t1)


def _beyond(u: float, w: float, limits: tuple[float, float]) -> bool:
    return abs(u) > limits[0] * (1.0 + 1e-9) or abs(w) > limits[1] * (1.0 + 1e-9)


def _at_limit(u: float, w: float, limits: tuple[float, float], tol: float) -> bool:
    return abs(u) >= limits[0] * (1.0 - tol) or abs(w) >= limits[1] * (1.0 - tol)


def recovered_at(rec: Recording, t_from: float, t_until: float, rules: Rules,
                 cmd_t: Sequence[float] | None = None,
                 err_t: Sequence[float] | None = None) -> float | None:
    """
    Return the start of the first span of ``rules.hold`` s after ``t_from`` that tracks.

    Tracks: every error sample below ``rules.bound``, a command received in every 0.5 s of it,
    every command within the limits. The span must end by ``t_until``; None if there is none.
    """
    cmd_t = [c[0] for c in rec.cmds] if cmd_t is None else cmd_t
    err_t = [e[0] for e in rec.errors] if err_t is None else err_t
    i0, i1 = _between(err_t, t_from, t_until)
    start: float | None = None
    last_cmd_check = t_from
    for i in range(i0, i1):
        t, e = rec.errors[i]
        ok = e < rules.bound
        if ok:
            # a command within the last 0.5 s (not a silence), and every command since the
            # previous sample within the limits
            k0, k1 = _between(cmd_t, t - 0.5, t)
            j0, j1 = _between(cmd_t, last_cmd_check, t)
            if k1 == k0:
                ok = False
            elif any(_beyond(u, w, rec.limits) for _, u, w in rec.cmds[j0:j1]):
                ok = False
        last_cmd_check = t
        if not ok:
            start = None
            continue
        if start is None:
            start = t
        if t - start >= rules.hold:
            return start
    return None


def judge_fault(rec: Recording, fr: FaultRecord, rules: Rules | None = None) -> FaultVerdict:
    """Judge one fault of ``rec`` by ``rules`` (see the module docstring)."""
    rules = rules or Rules()
    f = fr.fault
    cmd_t = [c[0] for c in rec.cmds]
    err_t = [e[0] for e in rec.errors]
    within = rules.within.get(f.kind, 15.0)
    t_until = min(fr.t_watch_end, fr.t_end + within)
    t_from = fr.t_end
    if f.kind == 'kill':  # tracking counts once the restarted process works
        t_from = fr.t_back if fr.t_back is not None else math.inf
    at = recovered_at(rec, t_from, t_until, rules, cmd_t, err_t)
    if at is None and f.kind != 'kill':
        # the error never left the bound: a span that began before the end counts from there
        start = recovered_at(rec, fr.t_start, t_until, rules, cmd_t, err_t)
        if start is not None and start <= fr.t_end:
            at = fr.t_end
    j0, j1 = _between(cmd_t, fr.t_start, fr.t_watch_end)
    window = rec.cmds[j0:j1]
    steps = [0.0, 0.0]
    for (_, u0, w0), (_, u1, w1) in zip(window, window[1:]):
        steps[0] = max(steps[0], abs(u1 - u0))
        steps[1] = max(steps[1], abs(w1 - w0))
    beyond = sum(1 for _, u, w in window if _beyond(u, w, rec.limits))
    v = FaultVerdict(index=f.index, kind=f.kind, what=f.describe(), recovered=at is not None,
                     recovery_s=None if at is None else max(0.0, at - fr.t_end),
                     max_step=(steps[0], steps[1]), beyond_limits=beyond, commands=len(window),
                     died=list(fr.died), error=fr.error, accepted=fr.accepted,
                     restart_s=None if fr.t_back is None else fr.t_back - fr.t_end)
    if f.kind in BAD_INPUTS:
        v.bad_messages = len(fr.sent)
        v.far_stamps = any(m in FAR_STAMPS for m in f.messages)
        for t, variant in zip(fr.sent, f.messages):
            if variant in EXEMPT:
                continue
            b0, b1 = _between(cmd_t, t - 1.0, t)
            a0, a1 = _between(cmd_t, t, t + rules.answer_window)
            before = any(_at_limit(u, w, rec.limits, rules.at_limit)
                         for _, u, w in rec.cmds[b0:b1])
            after = any(_at_limit(u, w, rec.limits, rules.at_limit)
                        for _, u, w in rec.cmds[a0:a1])
            v.full_scale += int(after and not before)
        nodes = SUBSCRIBERS[f.kind]
        if all(n in fr.rejected_before and n in fr.rejected_after for n in nodes):
            sent = f.messages[:len(fr.sent)]
            must = sum(1 for m in sent if m not in EXEMPT)
            plain = sum(1 for m in sent if m not in EXEMPT and m not in FAR_STAMPS)
            v.rejections = {n: fr.rejected_after[n] - fr.rejected_before[n] for n in nodes}
            v.refused = all(d >= must for d in v.rejections.values())
            if plain:
                v.refused_plain = all(d >= plain for d in v.rejections.values())
    if f.kind == 'param_valid':
        v.as_expected = fr.accepted is True
    elif f.kind == 'param_invalid':
        v.as_expected = fr.accepted is False
    elif f.kind in ('reset', 'save_state', 'sw1'):
        v.as_expected = fr.accepted is True
    state_t = [s[0] for s in rec.states]
    if f.kind == 'kill' and f.target == 'smnac_controller' and fr.saved is not None:
        k = bisect_left(state_t, fr.t_end if fr.t_back is None else fr.t_back)
        if k < len(rec.states):
            _, g1, g2, wn = rec.states[k]
            v.kept = (max(abs(g1 - fr.saved[0]), abs(g2 - fr.saved[1])),
                      abs(wn - fr.saved[2]))
    if f.kind in ('kill', 'stall'):
        j = bisect_left(cmd_t, max(fr.t_end, fr.t_back or 0.0, fr.t_learn or 0.0))
        drive = next((t for t, u, w in rec.cmds[j:bisect_right(cmd_t, t_until)]
                      if abs(u) > rules.driving[0] or abs(w) > rules.driving[1]), None)
        if drive is not None:
            s0, s1 = _between(state_t, drive, drive + rules.jump_window)
            rows = rec.states[s0:s1]
            if rows:
                # from the last row before that second: the first update of the window may
                # be the one that moves g^ most (the hold-off's release, at its start)
                _, g1, g2, wn = rec.states[s0 - 1] if s0 > 0 else rows[0]
                v.jump = (max(max(abs(r[1] - g1), abs(r[2] - g2)) for r in rows),
                          max(abs(r[3] - wn) for r in rows))
                if rec.true_g is not None:
                    (t1, t2), (b1, b2) = rec.true_g, settled_error(rec)
                    k = rules.overshoot
                    v.away = max(max(_away(r[1], g1, t1, b1, k), _away(r[2], g2, t2, b2, k))
                                 for r in rows)
    return v


def _max(values: Sequence[float | None]) -> float | None:
    vals = [x for x in values if x is not None]
    return max(vals) if vals else None


def summarise(verdicts: Sequence[FaultVerdict]) -> dict[str, dict[str, Any]]:
    """Return the per-kind figures of ``verdicts``, in the order of :data:`KINDS`."""
    out: dict[str, dict[str, Any]] = {}
    for kind in KINDS:
        vs = [v for v in verdicts if v.kind == kind]
        if not vs:
            continue
        row: dict[str, Any] = {
            'tried': len(vs), 'recovered': sum(v.recovered for v in vs),
            'worst_recovery_s': _max([v.recovery_s for v in vs]),
            'max_step': [max(v.max_step[0] for v in vs), max(v.max_step[1] for v in vs)],
            'beyond_limits': sum(v.beyond_limits for v in vs),
            'commands': sum(v.commands for v in vs),
            'died': sorted({d for v in vs for d in v.died}),
        }
        if kind in BAD_INPUTS:
            row['bad_messages'] = sum(v.bad_messages for v in vs)
            row['full_scale'] = sum(v.full_scale for v in vs)
            # every message of a burst refused; the messages without a far stamp refused
            row['refused'] = sum(bool(v.refused) for v in vs)
            row['far_stamp_bursts'] = sum(v.far_stamps for v in vs)
            row['plain_bursts'] = sum(v.refused_plain is not None for v in vs)
            row['plain_refused'] = sum(bool(v.refused_plain) for v in vs)
        if any(v.as_expected is not None for v in vs):
            row['as_expected'] = sum(bool(v.as_expected) for v in vs)
        restarts = [v.restart_s for v in vs if v.restart_s is not None]
        if kind == 'kill':
            row['worst_restart_s'] = max(restarts) if restarts else None
            row['restarts_seen'] = len(restarts)
        kept = [v.kept for v in vs if v.kept is not None]
        if kept:
            row['kept_g'] = max(k[0] for k in kept)
            row['kept_w'] = max(k[1] for k in kept)
            row['restarts_from_state'] = len(kept)
        jumps = [v.jump for v in vs if v.jump is not None]
        if jumps:
            row['jump_g'] = max(j[0] for j in jumps)
            row['jump_w'] = max(j[1] for j in jumps)
        aways = [v.away for v in vs if v.away is not None]
        if aways:
            row['away_g'] = max(aways)
        out[kind] = row
    return out


def judge_run(rec: Recording, rules: Rules | None = None) -> dict[str, Any]:
    """Return every fault's verdict, the per-kind summary and the run's totals."""
    rules = rules or Rules()
    verdicts = [judge_fault(rec, fr, rules) for fr in rec.faults]
    beyond_all = sum(1 for _, u, w in rec.cmds if _beyond(u, w, rec.limits))
    return {
        'rules': asdict(rules),
        'limits': list(rec.limits),
        'faults': [asdict(v) for v in verdicts],
        'kinds': summarise(verdicts),
        'totals': {
            'faults': len(verdicts), 'recovered': sum(v.recovered for v in verdicts),
            'commands': len(rec.cmds), 'beyond_limits': beyond_all,
            'max_abs_command': [max((abs(c[1]) for c in rec.cmds), default=0.0),
                                max((abs(c[2]) for c in rec.cmds), default=0.0)],
            'full_scale': sum(v.full_scale for v in verdicts),
            'bad_messages': sum(v.bad_messages for v in verdicts),
            'exits': dict(rec.exits),
            'span_s': rec.t_finish - rec.t_begin,
        },
    }


def _f(x: float | None, fmt: str = '.2f') -> str:
    return '-' if x is None else format(x, fmt)


def _yn(x: bool | None) -> str:
    return '-' if x is None else ('yes' if x else '**no**')


def format_report(result: dict[str, Any], command: str = 'smnac bench chaos') -> str:
    """Return the Markdown report of :func:`judge_run`'s result (plus the run's ``config``)."""
    r, tot = result['rules'], result['totals']
    cfg = result.get('config', {})
    lim = result['limits']
    windows = ', '.join(f'{k} {v:g} s' for k, v in r['within'].items())
    lines = [f'# Chaos bench (`{command}`)', '']
    if cfg:
        lines += [
            f'{tot["span_s"]:.0f} s of wall time (seed {cfg.get("seed")}), real time over DDS '
            f'in ROS domain {cfg.get("domain_id")} (localhost only): pioneer_sim (a 2DX with '
            'theta1, theta2 x2, odometry velocity noise '
            f'{cfg.get("noise")}), reference_publisher (figure eight x{cfg.get("time_scale")}), '
            'kinematic_controller, smnac_controller (Sw1 on, adapting, a state file). One fault '
            'at a time, each after 1-3 s of quiet and watched until it recovered (or its window '
            'ran out).', '']
    lines += [
        f'**Recovered**: within the window of its kind after the end of the fault, the '
        f'distance error of point h below {r["bound"] * 1000:g} mm for {r["hold"]:g} s in a '
        f'row, with commands coming and every one within the limits ({lim[0]:g} m/s, '
        f'{lim[1]:g} rad/s). Windows: ' + windows + '. '
        f'**Full-scale answer**: a command at a limit within {r["answer_window"]:g} s of one '
        'bad message, none in the second before it (a velocity reference beyond the limits but '
        'plausible is exempt: it must be clipped). **Refused**: every subscriber counted '
        '(rejected_* on /diagnostics) as many rejections as bad messages in the burst '
        '(all: every one; no far stamp: those without a far stamp). **Kept**: |delta '
        'g^| (and |delta |W||) from the state file saved before a kill of smnac_controller to '
        'the first state row after its restart (restarted frozen until that row, then '
        "adapting). **Restart**: from the restart to the new process's first output. "
        '**Jump**: the largest |delta g^| (|delta '
        '|W||) in the first second of driving after a stall or kill; **away**: how much '
        "further from the robot's true g (1 / theta1, 1 / theta2) g^ went in that second (past "
        'it: beyond its settled error, the median |g^ - g| of the last quarter).', '',
        '| kind | tried | recovered | worst recovery (s) | worst restart (s) | largest step '
        'u, omega | beyond '
        'limits | full-scale answers | bursts refused: all; no far stamp | expected answer | kept '
        '\\|dg^\\|, \\|d\\|W\\|\\| | jump \\|dg^\\|, \\|d\\|W\\|\\| | away |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for kind, k in result['kinds'].items():
        fs = (f'{k["full_scale"]} of {k["bad_messages"]} msgs' if 'full_scale' in k else '-')
        ref = (f'{k["refused"]}/{k["tried"]}; {k["plain_refused"]}/{k["plain_bursts"]}'
               if 'refused' in k else '-')
        exp = f'{k["as_expected"]}/{k["tried"]}' if 'as_expected' in k else '-'
        kept = (f'{k["kept_g"]:.2g}, {k["kept_w"]:.2g} ({k["restarts_from_state"]})'
                if 'kept_g' in k else '-')
        jump = f'{k["jump_g"]:.3g}, {k["jump_w"]:.3g}' if 'jump_g' in k else '-'
        away = f'{k["away_g"]:.3g}' if 'away_g' in k else '-'
        if k.get('worst_restart_s') is not None:
            restart = f'{k["worst_restart_s"]:.2f}'
        else:
            restart = '-'
        lines.append(
            f'| {kind} | {k["tried"]} | {k["recovered"]} | {_f(k["worst_recovery_s"])} | '
            f'{restart} | '
            f'{k["max_step"][0]:.3f}, {k["max_step"][1]:.3f} | {k["beyond_limits"]} of '
            f'{k["commands"]} | {fs} | {ref} | {exp} | {kept} | {jump} | {away} |')
    ex = tot['exits']
    lines += [
        '', f'Totals: {tot["faults"]} faults, {tot["recovered"]} recovered; {tot["commands"]} '
        f'commands, {tot["beyond_limits"]} beyond the limits (largest |u| '
        f'{tot["max_abs_command"][0]:.3f} m/s, |omega| {tot["max_abs_command"][1]:.3f} rad/s); '
        f'{tot["full_scale"]} full-scale answers to {tot["bad_messages"]} bad messages; '
        'processes that died on their own: '
        + (', '.join(f'{n} ({c})' for n, c in ex.items()) if ex else 'none') + '.', '',
        '## Every fault', '', '| # | fault | recovered (s) | step u, omega | beyond | '
        'full-scale | refused: all; no far stamp | answer |', '|---|---|---|---|---|---|---|---|']
    for v in result['faults']:
        rec = _f(v['recovery_s']) if v['recovered'] else '**no**'
        lines.append(
            f'| {v["index"]} | {v["what"]} | {rec} | {v["max_step"][0]:.3f}, '
            f'{v["max_step"][1]:.3f} | {v["beyond_limits"]} | '
            f'{v["full_scale"] if v["bad_messages"] else "-"} | '
            f'{_yn(v["refused"])}; {_yn(v["refused_plain"])} | '
            f'{"-" if v["accepted"] is None else ("accepted" if v["accepted"] else "refused")}'
            f'{" " + v["error"] if v["error"] else ""} |')
    lines.append('')
    return '\n'.join(lines)
