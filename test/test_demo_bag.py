"""
``smnac demo`` records every topic and reports the bag (ROS domain 20).

One short demo (30 s of sim time, Sw1 at 15 s, the payload picked up at 20 s) for the whole
module: its report (from the bag alone) against the demo's own numbers and the offline loop,
the learning figure from the recorded true theta, and its bag read back with rosbags and with
the ``mcap`` library's ROS 2 decoder (not ours).
"""

import json
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.interfaces import QosDurability

from smnac_ros.bag.reader import bag_info, read_messages
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.trajectory import figure8
from smnac_ros.graph import DEFAULT_TIME_SCALE, graph_env
import yaml

pytestmark = pytest.mark.timeout(180)

DOMAIN = 20
DURATION, SWITCH, LOAD_CHANGE, LOAD_FACTOR = 30.0, 15.0, 20.0, 2.0
SMNAC = [sys.executable, '-m', 'smnac_ros.cli']
#: summary.json keys of interface.md
INTERFACE_KEYS = ('rms_error_before_switch_m', 'rms_error_after_switch_m', 'max_error_m',
                  'switch_time_s')
#: the report's numbers against the demo's: the same samples through the same core.metrics
TOLERANCE = {'rel': 1e-9, 'abs': 1e-12}
GRAPH_TOPICS = ('/odom', '/cmd_vel', '/reference_trajectory', '/velocity_reference',
                '/smnac_controller/sw1_state', '/smnac_controller/state',
                '/pioneer_sim/ground_truth', '/pioneer_sim/true_theta', '/clock')


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo_bag') / 'demo'
    t0 = time.monotonic()
    proc = subprocess.run([*SMNAC, 'demo', '--domain-id', str(DOMAIN), '--output', str(out),
                           '--duration', f'{DURATION:g}', '--switch-at', f'{SWITCH:g}',
                           '--load-change-time', f'{LOAD_CHANGE:g}', '--load-factor',
                           f'{LOAD_FACTOR:g}'],
                          env=graph_env(DOMAIN), capture_output=True, text=True, timeout=150)
    wall = time.monotonic() - t0
    assert proc.returncode == 0, proc.stdout + proc.stderr
    print(f'\nsmnac demo --duration {DURATION:g} --switch-at {SWITCH:g} with recording and '
          f'report: {wall:.1f} s wall in all')
    return out, proc.stdout


def test_the_report_of_the_bag_equals_the_demos_own_numbers(demo):
    out, stdout = demo
    summary = json.loads((out / 'summary.json').read_text())
    report = json.loads((out / 'report' / 'summary.json').read_text())
    assert summary['samples'] == report['samples'] == summary['expected_samples'] == 301
    assert summary['switch_time_s'] == report['switch_time_s'] == SWITCH
    for key in (*INTERFACE_KEYS, 'rms_error_m', 'iae_m_s', 'control_effort', 'chattering',
                'duration_s'):
        assert report[key] is not None and report[key] == pytest.approx(
            summary[key], **TOLERANCE), key
    assert report['pose_source'] == 'pioneer_sim/ground_truth'
    assert summary['report_max_abs_difference'] < 1e-12
    print(f'report vs demo: largest difference {summary["report_max_abs_difference"]:.1e}; '
          f'RMS before Sw1 {1000 * report["rms_error_before_switch_m"]:.3f} mm, after '
          f'{1000 * report["rms_error_after_switch_m"]:.4f} mm')
    # and the core's offline loop for the same scenario: to rounding before the switch, 1 %
    # after it (README: the SMNAC's dead zone)
    scn = {'trajectory': figure8(DEFAULT_TIME_SCALE), 'duration': DURATION, 'switch_at': SWITCH,
           'control_period': 0.1, 'robot_theta': PIONEER_2DX, 'load_change_time': LOAD_CHANGE,
           'loaded_theta': PIONEER_2DX.loaded(LOAD_FACTOR)}
    sim = simulate(Scenario(**scn)).metrics
    assert report['rms_error_before_switch_m'] == pytest.approx(
        sim['rms_error_before_switch_m'], rel=1e-9)
    for key in ('rms_error_after_switch_m', 'max_error_m'):
        assert report[key] == pytest.approx(sim[key], rel=1e-2), key
    # and the frozen numbers of the summary are the core's with the adaptation off
    frozen = simulate(Scenario(**scn, adapt=False)).metrics
    assert summary['frozen_rms_error_after_switch_m'] == pytest.approx(
        frozen['rms_error_after_switch_m'], rel=1e-12)
    assert summary['frozen_steady_rms_error_m'] == pytest.approx(
        frozen['steady_rms_error_m'], rel=1e-12)
    # the learning figure's windows: 10 s from the switch on, the last one cut at the end
    assert [w[:2] for w in report['windowed_rms_after_switch_m']] == [[15.0, 25.0],
                                                                      [25.0, 30.0]]
    assert summary['report_windowed_rms_after_switch_m'] == report['windowed_rms_after_switch_m']
    figures = ['fig5_velocities.png', 'fig6_path.png', 'fig7_error.png', 'smnac_state.png',
               'learning.png']
    assert summary['report_figures'] == report['figures'] == figures
    for name in figures:
        png = (out / 'report' / name).read_bytes()
        assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 10_000, name
    assert 'report from the bag alone' in stdout and str(out / 'report') in stdout
    assert 'adapting' in stdout and 'frozen' in stdout and 'windows after Sw1' in stdout


def test_the_bag_holds_the_true_theta_and_its_change(demo):
    out, _ = demo
    bag = out / 'bag'
    msgs = read_messages(bag, ['/pioneer_sim/true_theta'])['/pioneer_sim/true_theta']
    assert [tuple(m['data'][1:]) for _, m in msgs] == [
        PIONEER_2DX.as_tuple(), PIONEER_2DX.loaded(LOAD_FACTOR).as_tuple()]
    assert msgs[0][1]['layout']['dim'][0]['label'] == \
        't,theta1,theta2,theta3,theta4,theta5,theta6'
    # in force from t = 0, and from the step that reached the payload time (the model's sum
    # of 0.1 s steps reaches 20 s during the step that ends at 20.1 s); whatever the receive
    # time, which lags when the machine is loaded
    assert msgs[0][1]['data'][0] == 0.0
    t_change = msgs[1][1]['data'][0]
    assert LOAD_CHANGE <= t_change <= LOAD_CHANGE + 0.1 + 1e-9
    report = json.loads((out / 'report' / 'summary.json').read_text())
    assert report['true_theta_change_times_s'] == [t_change]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in meta['topics_with_message_count']}['/pioneer_sim/true_theta']
    assert [(q['durability'], q['reliability']) for q in qos] == [('transient_local',
                                                                   'reliable')]


def test_smnac_report_reads_the_whole_bag(demo, tmp_path):
    # the recorder ran a few steps past the duration: before the switch nothing changes
    out, _ = demo
    proc = subprocess.run([*SMNAC, 'report', str(out / 'bag'), '--output', str(tmp_path),
                           '--json', '--no-figures'], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    whole = json.loads(proc.stdout)
    summary = json.loads((out / 'summary.json').read_text())
    assert whole['duration_s'] >= DURATION and whole['switch_time_s'] == SWITCH
    assert whole['rms_error_before_switch_m'] == pytest.approx(
        summary['rms_error_before_switch_m'], **TOLERANCE)


def test_the_bag_reads_the_same_with_rosbags_and_with_the_mcap_library(demo):
    out, _ = demo
    bag = out / 'bag'
    info = bag_info(bag)
    assert info.storage == 'mcap'
    assert set(GRAPH_TOPICS) <= set(info.topics), sorted(info.topics)
    counts = {t: m.message_count for t, m in info.topics.items()}
    ours = read_messages(bag)
    assert {t: len(v) for t, v in ours.items()} == counts

    theirs = {t: [] for t in counts}
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            theirs[channel.topic].append((message.log_time, decoded))
            if channel.topic == '/smnac_controller/sw1_state':
                qos = channel.metadata['offered_qos_profiles']
    assert {t: len(v) for t, v in theirs.items()} == counts
    print('messages per topic: ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items())))
    for topic in counts:  # the same receive times
        assert [t for t, _ in theirs[topic]] == [t for t, _ in ours[topic]], topic

    def stamp(h):
        return (h.stamp.sec, h.stamp.nanosec)

    # every odometry and ground-truth pose and twist, every command, every reference point
    for topic in ('/odom', '/pioneer_sim/ground_truth'):
        got = [(stamp(m.header), m.pose.pose.position.x, m.pose.pose.position.y,
                m.pose.pose.orientation.z, m.pose.pose.orientation.w, m.twist.twist.linear.x,
                m.twist.twist.angular.z) for _, m in theirs[topic]]
        want = [((m['header']['stamp']['sec'], m['header']['stamp']['nanosec']),
                 m['pose']['pose']['position']['x'], m['pose']['pose']['position']['y'],
                 m['pose']['pose']['orientation']['z'], m['pose']['pose']['orientation']['w'],
                 m['twist']['twist']['linear']['x'], m['twist']['twist']['angular']['z'])
                for _, m in ours[topic]]
        assert got == want, topic
    assert [(stamp(m.header), m.twist.linear.x, m.twist.angular.z)
            for _, m in theirs['/cmd_vel']] == [
        ((m['header']['stamp']['sec'], m['header']['stamp']['nanosec']),
         m['twist']['linear']['x'], m['twist']['angular']['z']) for _, m in ours['/cmd_vel']]
    assert [[(p.transforms[0].translation.x, p.transforms[0].translation.y,
              p.velocities[0].linear.x, p.velocities[0].linear.y) for p in m.points]
            for _, m in theirs['/reference_trajectory']] == [
        [(p['transforms'][0]['translation']['x'], p['transforms'][0]['translation']['y'],
          p['velocities'][0]['linear']['x'], p['velocities'][0]['linear']['y'])
         for p in m['points']] for _, m in ours['/reference_trajectory']]
    assert np.array_equal([list(m.data) for _, m in theirs['/smnac_controller/state']],
                          [list(m['data']) for _, m in ours['/smnac_controller/state']],
                          equal_nan=True)  # S and f^ are NaN while Sw1 is off
    assert [m.data for _, m in theirs['/smnac_controller/sw1_state']] == [False, True]

    # the whole run is there: every step of the ground truth from 0 to the duration
    stamps = {m['header']['stamp']['sec'] * 10 ** 9 + m['header']['stamp']['nanosec']
              for _, m in ours['/pioneer_sim/ground_truth']}
    assert {k * 10 ** 8 for k in range(301)} <= stamps

    # sw1_state is transient-local in metadata.yaml (a replay re-latches it), the data volatile
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    qos_by_topic = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
                    for t in meta['topics_with_message_count']}
    assert [q['durability'] for q in qos_by_topic['/smnac_controller/sw1_state']] == [
        'transient_local']
    assert {q['durability'] for q in qos_by_topic['/odom']} == {'volatile'}
    assert info.topics['/smnac_controller/sw1_state'].offered_qos[0].durability == \
        QosDurability.TRANSIENT_LOCAL
    assert 'durability: transient_local' in qos
