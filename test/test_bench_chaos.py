"""
The chaos bench (issue 20, smnac_ros.bench.chaos): its schedule, its judge, a seeded span.

The schedule and the judge are pure (marked no_ros, one by one). The span runs the real
processes (``smnac bench chaos --duration 52 --seed 1492 --domain-id 78``) once for the
module and checks what holds on main: every fault recovered by the stated rule, no process
died, the learned state kept across a restart from the state file, invalid parameter values
refused and valid ones accepted, the services answering, bad messages without a far stamp
refused. Seed 1492 puts, within its first eleven faults (which hold every kind), a velocity
reference beyond the limits while Sw1 is off, far-stamped odometry, velocity references and
references (the references while Sw1 is on) and a kill of smnac_controller. And the fixes of
issue 20: every cmd_vel within max_linear_speed / max_angular_speed (Sw1 off included), every
far-stamped message refused (counted as a rejection) and no full-scale answer to one bad
message; and no learning jump after an outage: in the first second of driving after a stall or
a kill, g^ goes no more than 0.05 further from the robot's true g, nor past it beyond the
judge's allowance (it may move towards it: the catch-up excites the robot, and that is
learning).

The figures are printed (``pytest -s``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from smnac_ros.bench.chaos import judge as J
from smnac_ros.bench.chaos.schedule import (BAD_VARIANTS, Fault, INVALID_PARAMETERS, KINDS,
                                            make_schedule, PROCESSES, STALL_RANGE,
                                            VALID_PARAMETERS)
from smnac_ros.cli import main

DOMAIN = 78
SEED = 1492
DURATION = 52.0
#: the learned state a restart from the state file may differ by: the first state row of the
#: restarted process may already have learned from one sample
KEPT_G = 0.01
KEPT_W = 0.05
#: g^ may go at most this much further from the true g (or past it) in the first second of
#: driving after an outage
JUMP_G = 0.05

LIMITS = (0.75, 1.75)


# -- the schedule -----------------------------------------------------------------------------


@pytest.mark.no_ros
def test_a_seed_gives_one_schedule_and_each_round_holds_every_kind():
    a, b = make_schedule(7, 40), make_schedule(7, 40)
    assert a == b
    assert make_schedule(8, 40) != a
    assert make_schedule(7, 12) == a[:12]
    assert make_schedule(7, 0) == []
    with pytest.raises(ValueError):
        make_schedule(7, -1)
    for start in range(0, 33, 11):  # a round: every kind once, Sw1 twice
        kinds = [f.kind for f in a[start:start + 11]]
        assert sorted(kinds) == sorted([*KINDS, 'sw1'])


@pytest.mark.no_ros
def test_the_faults_are_of_their_kind():
    faults = make_schedule(3, 220)
    on = True
    variants = {k: set() for k in BAD_VARIANTS}
    params = set()
    for i, f in enumerate(faults):
        assert f.index == i and 1.0 <= f.settle <= 3.0
        if f.kind == 'sw1':
            assert f.sw1_on is not on   # a toggle: off first, then on, ...
            on = f.sw1_on
        elif f.kind == 'stall':
            assert f.target in PROCESSES and STALL_RANGE[0] <= f.seconds <= STALL_RANGE[1]
        elif f.kind == 'kill':
            assert f.target in ('smnac_controller', 'kinematic_controller',
                                'reference_publisher')
        elif f.kind in BAD_VARIANTS:
            assert 1 <= len(f.messages) <= 4 and 0.4 <= f.spacing <= 0.6
            assert set(f.messages) <= set(BAD_VARIANTS[f.kind])
            variants[f.kind] |= set(f.messages)
        elif f.kind.startswith('param'):
            params.add((f.target, f.parameter, repr(f.value)))
        assert f.describe()
        assert f.to_dict()['kind'] == f.kind
    # twenty rounds use every variant and every parameter value
    assert variants == {k: set(v) for k, v in BAD_VARIANTS.items()}
    assert params == {(n, p, repr(v)) for n, p, v in VALID_PARAMETERS + INVALID_PARAMETERS}
    nan = next(f for f in faults if f.kind == 'param_invalid' and 'nan' in repr(f.value))
    assert nan.to_dict()['value'][0] == 'nan'


# -- the judge, on made-up recordings ---------------------------------------------------------


def _recording(err, cmds, states=()):
    """Return a recording sampled every 20 ms from 0 to 20 s: ``err(t)``, ``cmds(t)``."""
    rec = J.Recording(limits=LIMITS)
    for k in range(1001):
        t = 0.02 * k
        rec.errors.append((t, err(t)))
        rec.cmds.append((t + 0.005, *cmds(t)))
    rec.states = list(states)
    return rec


@pytest.mark.no_ros
def test_recovery_is_the_first_tracking_second_after_the_fault():
    rec = _recording(lambda t: 0.2 if 5.0 <= t < 8.0 else 0.01, lambda t: (0.2, 0.1))
    fr = J.FaultRecord(Fault('stall', 1.0, target='pioneer_sim'), 5.0, 6.0, 20.0)
    v = J.judge_fault(rec, fr)
    assert v.recovered and v.recovery_s == pytest.approx(2.0, abs=0.03)
    # its window: 25 s for a stall; 1.5 s is too short
    rules = J.Rules(within={'stall': 1.5})
    assert not J.judge_fault(rec, fr, rules).recovered
    # a fault the error never noticed: recovered at once
    fr = J.FaultRecord(Fault('reset', 1.0), 2.0, 2.1, 4.0)
    assert J.judge_fault(rec, fr).recovery_s == 0.0


@pytest.mark.no_ros
def test_a_command_beyond_the_limits_or_a_silence_is_not_recovered():
    rec = _recording(lambda t: 0.01, lambda t: (0.2, 2.0 if t > 5.0 else 0.1))
    fr = J.FaultRecord(Fault('sw1', 1.0, sw1_on=False), 5.0, 5.1, 20.0, accepted=True)
    v = J.judge_fault(rec, fr)
    assert not v.recovered and v.beyond_limits == v.commands - 1 > 700  # all but 5.0 s
    assert v.as_expected is True
    assert v.max_step == pytest.approx((0.0, 1.9))
    rec = _recording(lambda t: 0.01, lambda t: (0.2, 0.1))
    rec.cmds = [c for c in rec.cmds if not 5.0 < c[0] < 12.0]   # a controller that died
    fr = J.FaultRecord(Fault('kill', 1.0, target='kinematic_controller'), 5.0, 5.1, 20.0)
    assert not J.judge_fault(rec, fr).recovered   # the restarted process never seen
    fr.t_back = 12.0
    v = J.judge_fault(rec, fr)
    assert v.recovery_s == pytest.approx(6.9, abs=0.05)
    assert v.restart_s == pytest.approx(6.9)


@pytest.mark.no_ros
def test_full_scale_answers_and_refusals():
    # a command at the limit 0.1 s after the message at 5.0 s, and one at 9.0 s when the
    # commands were at the limit already
    def cmds(t):
        return (0.75 if 5.1 <= t < 5.3 or 8.0 <= t < 9.5 else 0.2, 0.1)

    rec = _recording(lambda t: 0.01, cmds)
    f = Fault('bad_odometry', 1.0, messages=('stamp_zero', 'nan'), spacing=4.0)
    fr = J.FaultRecord(f, 5.0, 9.0, 20.0, sent=[5.0, 9.0],
                       rejected_before={'kinematic_controller': 3, 'smnac_controller': 1},
                       rejected_after={'kinematic_controller': 4, 'smnac_controller': 2})
    v = J.judge_fault(rec, fr)
    assert v.full_scale == 1 and v.bad_messages == 2 and v.far_stamps
    assert v.refused is False and v.refused_plain is True   # the NaN, not the stamp
    fr.rejected_after = {'kinematic_controller': 5, 'smnac_controller': 2}
    assert J.judge_fault(rec, fr).refused is False          # smnac_controller missed one
    fr.rejected_after = {'kinematic_controller': 5, 'smnac_controller': 3}
    assert J.judge_fault(rec, fr).refused is True
    # a velocity reference beyond the limits is answered at the limits by design
    f = Fault('bad_velocity_reference', 1.0, messages=('beyond_limits',))
    fr = J.FaultRecord(f, 5.0, 5.0, 20.0, sent=[5.0], rejected_before={'smnac_controller': 0},
                       rejected_after={'smnac_controller': 0})
    v = J.judge_fault(rec, fr)
    assert v.full_scale == 0 and v.refused is True and v.refused_plain is None


@pytest.mark.no_ros
def test_learned_state_kept_and_learning_jumps():
    # state rows: g^ steady at (2.0, 3.0) until the kill, then the restart's rows from 7 s,
    # driving from 7.0 s, g^1 moving by 0.3 over that second, then settled at (2.26, 3.0)
    states = [(t / 100, 2.0, 3.0, 8.0) for t in range(0, 500)]
    states += [(7.0 + t / 100, 2.0 + 0.3 * t / 100, 3.0, 8.0 + t / 100) for t in range(0, 101)]
    states += [(8.01 + t / 100, 2.26, 3.0, 9.0) for t in range(0, 199)]
    rec = _recording(lambda t: 0.01, lambda t: (0.0, 0.0) if 5.0 < t < 7.0 else (0.2, 0.1),
                     states)
    fr = J.FaultRecord(Fault('kill', 1.0, target='smnac_controller'), 5.0, 5.5, 20.0,
                       saved=(2.0005, 3.0, 8.0), t_back=7.0, t_learn=7.0)
    v = J.judge_fault(rec, fr)
    assert v.recovered and v.restart_s == pytest.approx(1.5)
    assert v.kept == pytest.approx((0.0005, 0.0))
    assert v.jump == pytest.approx((0.3, 1.0), abs=0.01)
    summary = J.summarise([v])['kill']
    assert summary['kept_g'] == pytest.approx(0.0005) and summary['restarts_from_state'] == 1
    assert summary['jump_g'] == pytest.approx(0.3, abs=0.01)
    assert summary['worst_restart_s'] == pytest.approx(1.5)
    assert v.away is None and 'away_g' not in summary  # the true g unknown
    # towards the robot's true g: learning, not a jump; away from it: the jump
    rec.true_g = (2.5, 3.0)
    assert J.judge_fault(rec, fr).away == pytest.approx(0.0, abs=1e-12)
    rec.true_g = (2.2, 3.0)  # 0.1 past it, where it settles 0.06 past it: 0.04
    assert J.settled_error(rec) == pytest.approx((0.06, 0.0), abs=1e-9)
    assert J.judge_fault(rec, fr, J.Rules(overshoot=0.0)).away == pytest.approx(0.04, abs=1e-3)
    # ... less 0.15 x the 0.2 it came from: 0.01
    assert J.judge_fault(rec, fr).away == pytest.approx(0.01, abs=1e-3)
    rec.true_g = (1.5, 3.2)
    v = J.judge_fault(rec, fr)
    assert v.away == pytest.approx(0.3, abs=0.01)
    assert J.summarise([v])['kill']['away_g'] == pytest.approx(0.3, abs=0.01)


@pytest.mark.no_ros
def test_a_jump_at_the_first_update_of_the_second_counts():
    # the hold-off's release: the restart's rows hold (2.0, 3.0) until 7.0 s, and the first
    # row of the second of driving (7.01 s) is already at 1.0, 0.5 past the true 1.5 from 0.5
    # before it; then back to the truth. Judged from that first row it was no jump (a failing
    # fresh-clone run of the chaos span: 0.39 judged so, 1.5 from the row before it)
    states = [(t / 100, 2.0, 3.0, 8.0) for t in range(0, 500)]
    states += [(6.9 + t / 100, 2.0, 3.0, 8.0) for t in range(0, 11)]
    states += [(7.01 + t / 100, 1.0, 3.0, 8.0) for t in range(0, 50)]
    states += [(7.51 + t / 100, 1.5, 3.0, 8.0) for t in range(0, 250)]
    rec = _recording(lambda t: 0.01, lambda t: (0.0, 0.0) if 5.0 < t < 7.0 else (0.2, 0.1),
                     states)
    rec.true_g = (1.5, 3.0)
    fr = J.FaultRecord(Fault('kill', 1.0, target='smnac_controller'), 5.0, 5.5, 20.0,
                       saved=(2.0, 3.0, 8.0), t_back=6.9, t_learn=6.9)
    v = J.judge_fault(rec, fr)
    assert v.jump == pytest.approx((1.0, 0.0), abs=1e-9)
    assert J.settled_error(rec) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert v.away == pytest.approx(0.5 - 0.15 * 0.5, abs=1e-9)


@pytest.mark.no_ros
def test_away_by_hand():
    assert J._away(2.3, 2.0, 2.5) == pytest.approx(-0.3)      # towards the truth
    assert J._away(1.7, 2.0, 2.5) == pytest.approx(0.3)       # away from it
    assert J._away(2.7, 2.0, 2.5) == pytest.approx(0.2)       # past it
    assert J._away(2.7, 2.0, 2.5, 0.05) == pytest.approx(0.15)  # ... beyond its settled error
    assert J._away(2.53, 2.0, 2.5, 0.05) == 0.0               # ... within it: converged
    assert J._away(1.7, 2.0, 2.5, 0.5) == pytest.approx(0.3)  # moving away: no allowance
    # past it after a long travel: less a share of the 1.5 it came from (0.1 x 1.5 = 0.15)
    assert J._away(0.7, 2.5, 1.0, 0.05, 0.1) == pytest.approx(0.3 - 0.05 - 0.15)
    assert J._away(0.9, 2.5, 1.0, 0.0, 0.1) == 0.0
    assert J._away(3.0, 2.5, 1.0, 0.0, 0.1) == pytest.approx(0.5)  # away: no share either


@pytest.mark.no_ros
def test_the_report_has_a_row_per_kind():
    rec = _recording(lambda t: 0.01, lambda t: (0.2, 0.1))
    rec.faults = [J.FaultRecord(Fault('reset', 1.0, index=0), 2.0, 2.1, 4.0, accepted=True),
                  J.FaultRecord(Fault('param_invalid', 1.0, target='smnac_controller',
                                      parameter='eta', value=[-1.0, 0.1], index=1),
                                5.0, 5.1, 8.0, accepted=False)]
    rec.t_finish = 20.0
    res = J.judge_run(rec)
    assert res['totals']['faults'] == res['totals']['recovered'] == 2
    assert res['kinds']['param_invalid']['as_expected'] == 1
    text = J.format_report(res)
    assert '| reset | 1 | 1 |' in text and '| param_invalid | 1 | 1 |' in text
    assert '\n| 1 | smnac_controller eta=[-1.0, 0.1] |' in text


@pytest.mark.no_ros
def test_the_cli_refuses_a_bad_duration(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['bench', 'chaos', '--duration', '-3'])
    assert exc.value.code == 2
    assert '--duration' in capsys.readouterr().err


# -- a seeded span of the real graph ----------------------------------------------------------


@pytest.fixture(scope='module')
def span(tmp_path_factory):
    """Run the seeded span once for the module; return its judged result."""
    from smnac_ros.bench.chaos.run import run_chaos

    out = tmp_path_factory.mktemp('chaos')
    result = run_chaos(duration=DURATION, seed=SEED, domain_id=DOMAIN, out=Path(out))
    print('\n' + J.format_report(result, f'smnac bench chaos --duration {DURATION:g} --seed '
                                 f'{SEED} --domain-id {DOMAIN}'))
    return result


def _faults(span, kind):
    return [v for v in span['faults'] if v['kind'] == kind]


@pytest.mark.timeout(300)
def test_every_kind_is_tried_and_every_fault_recovers(span):
    kinds = span['kinds']
    assert set(kinds) == set(KINDS), sorted(kinds)
    late = [(v['index'], v['what'], v['recovery_s']) for v in span['faults']
            if not v['recovered']]
    assert not late, late
    assert span['totals']['exits'] == {}
    assert not [v for v in span['faults'] if v['died'] or v['error']]


@pytest.mark.timeout(300)
def test_a_restart_resumes_what_was_learned(span):
    kills = [v for v in _faults(span, 'kill') if v['what'].startswith('SIGKILL smnac')]
    assert kills and all(v['kept'] is not None for v in kills), kills
    for v in kills:
        assert v['kept'][0] <= KEPT_G and v['kept'][1] <= KEPT_W, v


@pytest.mark.timeout(300)
def test_services_and_parameters_answer_as_they_must(span):
    for kind in ('sw1', 'reset', 'save_state', 'param_valid', 'param_invalid'):
        wrong = [(v['what'], v['accepted']) for v in _faults(span, kind) if not v['as_expected']]
        assert not wrong, (kind, wrong)


@pytest.mark.timeout(300)
def test_bad_messages_without_a_far_stamp_are_refused(span):
    bursts = [v for k in ('bad_odometry', 'bad_velocity_reference', 'bad_reference')
              for v in _faults(span, k) if v['refused_plain'] is not None]
    assert bursts
    assert all(v['refused_plain'] for v in bursts), [(v['what'], v['rejections'])
                                                     for v in bursts]


@pytest.mark.timeout(300)
def test_every_command_is_within_the_limits(span):
    tot = span['totals']
    assert tot['beyond_limits'] == 0, tot['max_abs_command']


@pytest.mark.timeout(300)
def test_far_stamps_are_refused_and_never_answered_at_full_scale(span):
    bursts = [v for k in ('bad_odometry', 'bad_velocity_reference', 'bad_reference')
              for v in _faults(span, k)]
    assert any(v['far_stamps'] for v in bursts)
    assert all(v['refused'] for v in bursts), [(v['what'], v['rejections']) for v in bursts]
    assert span['totals']['full_scale'] == 0


@pytest.mark.timeout(300)
def test_no_learning_jump_after_an_outage(span):
    # before the regression's filters ran on every interval (the hold-off, adapt false), the
    # restarted smnac_controller's g^ went 0.54 further from the truth in this span (1.16
    # with them running only while learning; both judged before the settled-error allowance,
    # which is 0.04-0.12 here)
    jumps = [(v['what'], v['jump'], v['away']) for k in ('kill', 'stall')
             for v in _faults(span, k) if v['jump'] is not None]
    print('\nlearning after an outage (|dg^|, |d|W||; further from the true g): '
          + '; '.join(f'{w}: {j[0]:.3f}, {j[1]:.3f}; {a:.3f}' for w, j, a in jumps))
    assert any(w.startswith('SIGKILL smnac') for w, _, _ in jumps), jumps
    assert all(a <= JUMP_G for _, _, a in jumps), jumps
