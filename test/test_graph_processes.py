"""
The graph's process group without ROS: a child that dies, the stop's signals and order.

The children are small Python scripts (a process description with its own command line, as
:class:`smnac_ros.bench.relay.RelayProcess` is) that log what they receive.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from smnac_ros.graph import DemoError, graph_env, ProcessGroup

pytestmark = pytest.mark.timeout(60)

#: a child: logs 'ready' once its handlers are in, then what it receives, with the time
CHILD = """
import signal, sys, time
def log(text):
    print(f'{{time.monotonic():.6f}} {{text}}', flush=True)
def on(sig, frame):
    log(signal.Signals(sig).name)
    time.sleep({linger})
    sys.exit({code})
for name in {handled}:
    signal.signal(getattr(signal, name), on)
for name in {ignored}:
    signal.signal(getattr(signal, name), signal.SIG_IGN)
log('ready')
{body}
"""


@dataclass
class Script:
    """A process description that runs a Python snippet."""

    name: str
    code: str
    stop_last: bool = False
    stop_timeout: float | None = None

    def argv(self) -> list[str]:
        """Return the command line."""
        return [sys.executable, '-c', self.code]


def child(name, handled=('SIGINT', 'SIGTERM'), ignored=(), body='time.sleep(60)', code=0,
          linger=0.0, **kwargs):
    """Return a Script that logs the signals ``handled`` and then exits with ``code``."""
    return Script(name, textwrap.dedent(CHILD.format(
        handled=tuple(handled), ignored=tuple(ignored), body=body, code=code,
        linger=linger)), **kwargs)


def wait_for(cond, timeout=10.0):
    """Wait until ``cond()`` holds; fail after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, 'timed out'
        time.sleep(0.02)


def log_lines(log_dir: Path, name: str) -> list[tuple[float, str]]:
    """Return a child's log as (monotonic time, text) pairs."""
    path = log_dir / f'{name}.log'
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        t, _, text = line.partition(' ')
        out.append((float(t), text))
    return out


def ready(log_dir, *names):
    """Return True once every child ``names`` has logged 'ready'."""
    return all(any(text == 'ready' for _, text in log_lines(log_dir, n)) for n in names)


def test_a_child_that_dies_is_a_demo_error_naming_it_and_its_last_line(tmp_path):
    with ProcessGroup(graph_env(101), tmp_path) as group:
        group.start(child('steady'))
        group.start(child('dying', body="log('no config file'); sys.exit(3)"))
        wait_for(lambda: group.exit_codes()['dying'] is not None)
        with pytest.raises(DemoError, match=r'^dying exited with code 3: [0-9.]+ no config '
                                            r'file$'):
            group.check()
        assert group.exit_codes()['steady'] is None


def test_stop_sends_sigint_then_sigterm_then_sigkill(tmp_path):
    group = ProcessGroup(graph_env(101), tmp_path)
    group.start(child('polite'))
    group.start(child('deaf', handled=('SIGTERM',), ignored=('SIGINT',), code=4))
    group.start(child('stubborn', handled=(), ignored=('SIGINT', 'SIGTERM')))
    wait_for(lambda: ready(tmp_path, 'polite', 'deaf', 'stubborn'))
    t0 = time.monotonic()
    group.stop(timeout=1.0)
    wall = time.monotonic() - t0
    assert group.exit_codes() == {'polite': 0, 'deaf': 4, 'stubborn': -signal.SIGKILL}
    assert [text for _, text in log_lines(tmp_path, 'polite')] == ['ready', 'SIGINT']
    assert [text for _, text in log_lines(tmp_path, 'deaf')] == ['ready', 'SIGTERM']
    # SIGINT, 1 s; SIGTERM, 2 s; SIGKILL
    assert 3.0 <= wall < 6.0


def test_the_stop_last_process_gets_sigint_once_the_others_have_exited(tmp_path):
    group = ProcessGroup(graph_env(101), tmp_path)
    group.start(child('recorder', stop_last=True, stop_timeout=5.0))
    group.start(child('node', linger=0.5))
    wait_for(lambda: ready(tmp_path, 'recorder', 'node'))
    group.stop(timeout=3.0)
    assert group.exit_codes() == {'recorder': 0, 'node': 0}
    node_sigint = next(t for t, text in log_lines(tmp_path, 'node') if text == 'SIGINT')
    recorder_sigint = next(t for t, text in log_lines(tmp_path, 'recorder')
                           if text == 'SIGINT')
    assert recorder_sigint >= node_sigint + 0.5


def test_children_have_their_own_session_and_die_with_their_supervisor(tmp_path):
    """A terminal's Ctrl-C reaches only the supervisor; a killed supervisor leaves no child."""
    supervisor = textwrap.dedent(f"""
        import os, signal, sys, time
        sys.path[:0] = {sys.path!r}
        from smnac_ros.graph import ProcessGroup
        group = ProcessGroup(dict(os.environ))
        proc = group.start(type('S', (), {{'name': 'sleeper', 'stop_last': False,
                                           'stop_timeout': None,
                                           'argv': lambda self: [sys.executable, '-c',
                                                                 'import time; time.sleep(60)']
                                           }})())
        print(proc.pid, os.getsid(proc.pid), os.getsid(0), flush=True)
        time.sleep(60)
    """)
    sup = subprocess.Popen([sys.executable, '-c', supervisor], stdout=subprocess.PIPE,
                           text=True)
    try:
        pid, child_sid, sup_sid = (int(v) for v in sup.stdout.readline().split())
        assert child_sid == pid != sup_sid
        sup.kill()
        sup.wait(5.0)

        def gone():
            try:
                stat = Path(f'/proc/{pid}/stat').read_text()
            except OSError:
                return True
            return stat.rsplit(')', 1)[1].split()[0] == 'Z'

        wait_for(gone, 5.0)
    finally:
        if sup.poll() is None:
            sup.kill()
            sup.wait()
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, UnboundLocalError):
            pass


@pytest.mark.skipif(not Path('/proc/self/autogroup').exists(),
                    reason='no autogroup scheduling in this kernel: a child keeps its nice anyway')
def test_children_keep_their_parents_autogroup_priority(tmp_path):
    """A supervisor at autogroup nice 7 starts its child, in a new session, at nice 7 too."""
    supervisor = textwrap.dedent(f"""
        import os, sys, time
        sys.path[:0] = {sys.path!r}
        os.setsid()  # a session (and autogroup) of its own, not the test worker's
        open('/proc/self/autogroup', 'w').write('7\\n')
        from smnac_ros.graph import ProcessGroup
        group = ProcessGroup(dict(os.environ))
        proc = group.start(type('S', (), {{'name': 'sleeper', 'stop_last': False,
                                           'stop_timeout': None,
                                           'argv': lambda self: [sys.executable, '-c',
                                                                 'import time; time.sleep(60)']
                                           }})())
        time.sleep(0.5)
        print(open('/proc/self/autogroup').read().split()[-1],
              open(f'/proc/{{proc.pid}}/autogroup').read().split()[-1],
              os.getsid(proc.pid) == proc.pid, flush=True)
        group.stop(timeout=1.0)
    """)
    out = subprocess.run([sys.executable, '-c', supervisor], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['7', '7', 'True']


def test_fast_discovery_points_fast_dds_at_the_packages_profile_unless_told_otherwise():
    import xml.etree.ElementTree as ET

    from smnac_ros.graph import fast_discovery, graph_env, PROFILE_VARIABLES

    bare = {k: v for k, v in os.environ.items()
            if k not in PROFILE_VARIABLES and k != 'RMW_IMPLEMENTATION'}
    env = graph_env(7, bare)
    profile = env[PROFILE_VARIABLES[0]]
    root = ET.parse(profile).getroot()
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    period = root.find('p:participant/p:rtps/p:builtin/p:discovery_config/p:leaseAnnouncement',
                       ns)
    assert root.find('p:participant', ns).get('is_default_profile') == 'true'
    assert (int(period.find('p:sec', ns).text), int(period.find('p:nanosec', ns).text)) == (
        0, 200_000_000)
    # the user's own profile, or another RMW, is left alone
    mine = {**bare, 'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    assert fast_discovery(mine) == mine
    cyclone = {**bare, 'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert fast_discovery(cyclone) == cyclone
    assert fast_discovery({**bare, 'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'})[
        PROFILE_VARIABLES[0]] == profile
