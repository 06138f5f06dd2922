"""
Shared pytest fixtures of the smnac_ros tests, and what a skip means.

Under `make test` (SMNAC_TEST_STRICT=1) whatever the Makefile or CI provides is a failure when
it is missing, never a skip (:func:`skip_or_fail`): a tool, the installed package, colcon,
iproute2, root for the network namespaces of test_distributed.py, tc netem or a TUN device.
Two kinds of test are skipped also there: those run only on request (test_soak.py's full soak,
SMNAC_SOAK_HOURS) and those the kernel or container forbids outright, which no install can
change (:func:`skip_forbidden`: network namespaces refused). Every skip names its reason in
the short test summary (``-rs`` is on for every run of the suite).
"""

from contextlib import contextmanager
import os
from pathlib import Path
import sys
import traceback
from typing import Iterator

import pytest
from smnac_ros.graph.processes import fast_discovery

#: the source tree (the directory holding setup.py and package.xml)
REPO_ROOT = Path(__file__).resolve().parents[1]

#: set by `make test`: a missing tool or install is a failure there, never a skip
STRICT = os.environ.get('SMNAC_TEST_STRICT', '') not in ('', '0')

# every DDS participant of the suite, this process's and those of the processes it starts,
# announces itself every 0.2 s (config/fastdds_discovery.xml): a graph connects in about
# 1.5 s, where a missed first announcement used to cost the 3 s of Fast DDS's default period
os.environ.update(fast_discovery(dict(os.environ)))


#: the marker of a test file that starts no ROS process and sends no DDS traffic (core maths,
#: offline CLI runs, bags, lint, colcon builds): `pytestmark = pytest.mark.no_ros` (registered
#: in setup.cfg). Under pytest-xdist (`make test` runs three workers) each group has a worker of
#: its own: the marked tests, group "concurrent", run in one, at the lowest CPU priority (nice
#: 19: they take what the other leaves idle); the files of LOCKSTEP_GRAPHS, group "lockstep",
#: in a third, at that priority too; every other test, including any new file until it is
#: marked, is in group "ros" and runs in the last, one test after another as without xdist,
#: so that two real-time graphs never share the CPUs nor a ROS domain and no graph waits for a
#: core behind the numerics. A marked file imports no rclpy at import time, so that its pure
#: maths runs where ROS is not installed; one that needs rclpy for some tests (message
#: serialization, in-process nodes) imports it in :func:`ros_imports`, which skips those there
NO_ROS = 'no_ros'

#: the niceness of the worker that runs the "concurrent" group
CONCURRENT_NICE = 19


#: the files of group "ros" that run first, while the "concurrent" worker is busy (about the
#: first 70 s): node tests with generous timing, which passed in every run beside it (bags
#: played and recorded in real time, the latency harness, `smnac switch`, process groups)
ROS_FIRST = ('test_bag_nodes', 'test_bench_compute', 'test_cli_switch', 'test_graph_processes',
             'test_nodes_carry_over', 'test_nodes_sim_theta', 'test_nodes_reference')


#: the files whose graphs run in lockstep or on a clock the test drives (the demo's, a bag's
#: sim time): their figures do not depend on the wall clock, so they run beside the real-time
#: graphs of group "ros", each in ROS domains of its own, at the concurrent group's priority
#: (their processes too: graph.ProcessGroup starts each at its parent's); 56 s of the 700 s
#: that group "ros" took one after another
LOCKSTEP_GRAPHS = ('test_demo', 'test_demo_bag', 'test_reference_bag')
#: the groups whose worker takes the lowest CPU priority
NICE_GROUPS = ('concurrent', 'lockstep')


def is_no_ros(item: pytest.Item) -> bool:
    """Tell whether a test carries the marker NO_ROS, from its file or its own."""
    return item.get_closest_marker(NO_ROS) is not None


def group_of(item: pytest.Item) -> str:
    """Return the xdist group of a test: "concurrent" (no_ros), "lockstep" or "ros"."""
    if is_no_ros(item):
        return 'concurrent'
    return 'lockstep' if item.path.stem in LOCKSTEP_GRAPHS else 'ros'


def pytest_collection_modifyitems(config, items):
    """Put each test in its xdist group (:func:`group_of`), ROS_FIRST first."""
    first = {stem: i for i, stem in enumerate(ROS_FIRST)}
    items.sort(key=lambda item: first.get(item.path.stem, len(first)))  # stable
    for item in items:
        item.add_marker(pytest.mark.xdist_group(group_of(item)))


def _yield_the_cpu() -> None:
    """
    Give this process and its children the lowest CPU priority against every other process.

    With autogroup scheduling (Linux's default on desktops and in many VMs) a nice value
    counts only against processes of the same session, and every node a test starts has a
    session of its own: so first a session of its own for this worker, then its group's nice.
    """
    try:
        os.setsid()
    except OSError:  # already a session leader: its group is its own
        pass
    try:
        Path('/proc/self/autogroup').write_text(f'{CONCURRENT_NICE}\n')
    except OSError:  # no autogroup scheduling here: the nice value alone does it
        pass
    os.setpriority(os.PRIO_PROCESS, 0, CONCURRENT_NICE)


#: the one ROS domain a test marked no_ros may join: in-process nodes whose callbacks
#: the test calls itself, no traffic (test_node_updates)
NO_TRAFFIC_DOMAIN = 230


@pytest.fixture(autouse=True)
def _concurrent_tests_yield_the_cpu(request, monkeypatch):
    """
    Run a test marked no_ros as its group must: no ROS traffic, the lowest CPU priority.

    In any run, such a test fails at once if it starts a ProcessGroup or joins a ROS domain
    other than NO_TRAFFIC_DOMAIN (its file must then lose the marker); a graph that a
    subprocess starts on its own is not seen here. Where rclpy is not installed there is no
    domain to join and only ProcessGroup is watched. In an xdist worker the process of a
    test of NICE_GROUPS (no_ros, or of LOCKSTEP_GRAPHS) takes the lowest CPU priority
    (:func:`_yield_the_cpu`).
    """
    if is_no_ros(request.node):
        from smnac_ros.graph.processes import ProcessGroup
        stem = request.node.path.stem

        def refuse(what):
            pytest.fail(f'{stem} is marked {NO_ROS} (pytest.mark.{NO_ROS}, test/conftest.py: '
                        f'tests that start no ROS process and send no DDS traffic) but {what}: '
                        'take the marker off', pytrace=False)

        try:
            import rclpy
        except ImportError:  # no ROS here: the pure maths runs without it
            rclpy = None
        if rclpy is not None:
            real_init = rclpy.init

            def init(*args, **kwargs):
                if kwargs.get('domain_id') != NO_TRAFFIC_DOMAIN:
                    refuse(f'joins ROS domain {kwargs.get("domain_id")}')
                return real_init(*args, **kwargs)

            monkeypatch.setattr(rclpy, 'init', init)
        monkeypatch.setattr(ProcessGroup, 'start',
                            lambda self, spec, *a, **k: refuse(f'starts {spec.name}'))
    if (group_of(request.node) in NICE_GROUPS and os.environ.get('PYTEST_XDIST_WORKER')
            and os.getpriority(os.PRIO_PROCESS, 0) < CONCURRENT_NICE):
        _yield_the_cpu()
    yield


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    """Show every skip's reason in the short test summary (as ``-rs`` would)."""
    chars = config.option.reportchars or ''
    if not set(chars) & set('saAN'):
        config.option.reportchars = chars + 's'


def skip_or_fail(reason):
    """
    Skip the calling test, or fail it under `make test` (SMNAC_TEST_STRICT=1).

    Use it where a test needs something the Makefile installs (colcon, the package in the
    venv): a plain `pytest` elsewhere may skip, but `make test` and CI must not.
    """
    if STRICT:
        pytest.fail(reason + ' (SMNAC_TEST_STRICT is set, so this is a failure)')
    pytest.skip(reason)


def skip_forbidden(reason):
    """
    Skip the calling test, also under `make test`: the kernel or container forbids it here.

    Only for what no install can change (a container that refuses network namespaces); the
    reason says so in the summary line.
    """
    pytest.skip(f'{reason} (forbidden by the kernel or container: no install can change it, '
                'so this is a skip also under SMNAC_TEST_STRICT)')


def _from_ros(name: str) -> bool:
    """Tell whether module ``name`` comes with ROS 2 (rclpy, rosidl, message packages)."""
    top = name.partition('.')[0]
    return (top in ('rclpy', 'rpyutils', 'builtin_interfaces')
            or top.startswith(('rosidl', 'rcl_', 'ament_'))
            or top.endswith(('_msgs', '_srvs', '_interfaces')))


@contextmanager
def ros_imports() -> Iterator[None]:
    """
    Import what comes with ROS 2 inside this block; where ROS is missing, skip what needs it.

    For a file marked no_ros whose pure maths must run where rclpy is not installed: its
    imports of rclpy (or of smnac_ros modules that import it, or of messages) go in a ``with
    ros_imports():`` block, at the top of the file (the whole file is skipped there) or in the
    test that needs them (that test alone is). Under `make test` (SMNAC_TEST_STRICT=1) the venv
    has ROS, so a missing module is a failure there; an ImportError of any other module is
    raised as it is.
    """
    try:
        yield
    except ImportError as exc:
        if not _from_ros(exc.name or ''):
            raise
        where = next(f for f in traceback.extract_tb(exc.__traceback__)
                     if f.filename != __file__)  # the import in the test file
        reason = (f'{Path(where.filename).name}:{where.lineno} needs ROS 2, which is not '
                  f'installed here ({exc})')
        if STRICT:
            pytest.fail(reason + ' (SMNAC_TEST_STRICT is set, so this is a failure)',
                        pytrace=False)
        pytest.skip(reason, allow_module_level=True)


@pytest.fixture(scope='session')
def repo_root():
    """Return the source tree of the package."""
    return REPO_ROOT


@pytest.fixture(scope='session')
def venv_bin():
    """Return the directory of the running interpreter (the venv's bin/ under `make test`)."""
    return Path(sys.executable).parent


@pytest.fixture
def ros_env(monkeypatch):
    """
    Return an environment for child ROS processes, isolated to this machine.

    The domain id comes from ROS_DOMAIN_ID when set (the Makefile sets 42), else 42.
    """
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', '42')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env
