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

import os
from pathlib import Path
import sys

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


#: the test files that start no ROS process and send no DDS traffic (core maths, offline CLI
#: runs, bags, lint, colcon builds). Under pytest-xdist (`make test` runs two workers) each
#: group has a worker of its own: these files, group "concurrent", run in one, at the lowest
#: CPU priority (nice 19: they take what the other leaves idle); every other file, including
#: any new one until it is listed here, is in group "ros" and runs in the other, one test
#: after another as without xdist, so that two real-time graphs never share the CPUs nor a ROS
#: domain and no graph waits for a core behind the numerics
CONCURRENT_FILES = frozenset({
    'test_bag_io', 'test_bench', 'test_cli_sim', 'test_drive', 'test_evaluation',
    'test_smnac_reference', 'test_filters', 'test_flake8', 'test_graph_readiness',
    'test_graph_run',
    'test_graph_table', 'test_horizon', 'test_identify', 'test_identify_excitation',
    'test_inputs', 'test_kinematic', 'test_launch_file', 'test_learning', 'test_loop',
    'test_metrics', 'test_model', 'test_node_updates', 'test_packaging', 'test_pep257',
    'test_plausibility', 'test_playback', 'test_rbf', 'test_reference', 'test_reference_parse',
    'test_report', 'test_report_learning', 'test_simulator', 'test_smnac', 'test_soak',
    'test_state_resume', 'test_trajectory', 'test_transactional',
})
#: the niceness of the worker that runs the "concurrent" group
CONCURRENT_NICE = 19


#: the files of group "ros" that run first, while the "concurrent" worker is busy (about the
#: first 70 s): node tests with generous timing, which passed in every run beside it (bags
#: played and recorded in real time, the latency harness, `smnac switch`, process groups)
ROS_FIRST = ('test_bag_nodes', 'test_bench_compute', 'test_cli_switch', 'test_graph_processes',
             'test_nodes_carry_over', 'test_nodes_sim_theta', 'test_nodes_reference')


def pytest_collection_modifyitems(config, items):
    """Put each test in xdist group "concurrent" or "ros", ROS_FIRST's files first."""
    first = {stem: i for i, stem in enumerate(ROS_FIRST)}
    items.sort(key=lambda item: first.get(item.path.stem, len(first)))  # stable
    for item in items:
        group = 'concurrent' if item.path.stem in CONCURRENT_FILES else 'ros'
        item.add_marker(pytest.mark.xdist_group(group))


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


#: the one ROS domain a test of CONCURRENT_FILES may join: in-process nodes whose callbacks
#: the test calls itself, no traffic (test_node_updates)
NO_TRAFFIC_DOMAIN = 230


@pytest.fixture(autouse=True)
def _concurrent_tests_yield_the_cpu(request, monkeypatch):
    """
    Run a test of CONCURRENT_FILES as that group must: no ROS traffic, the lowest CPU priority.

    In any run, such a test fails at once if it starts a ProcessGroup or joins a ROS domain
    other than NO_TRAFFIC_DOMAIN (its file must then leave CONCURRENT_FILES); a graph that a
    subprocess starts on its own is not seen here. In an xdist worker the process takes the
    lowest CPU priority (:func:`_yield_the_cpu`).
    """
    stem = request.node.path.stem
    if stem in CONCURRENT_FILES:
        import rclpy
        from smnac_ros.graph.processes import ProcessGroup

        def refuse(what):
            pytest.fail(f'{stem} is in CONCURRENT_FILES (test/conftest.py: tests that start '
                        f'no ROS process and send no DDS traffic) but {what}: take it out of '
                        'that list', pytrace=False)

        real_init = rclpy.init

        def init(*args, **kwargs):
            if kwargs.get('domain_id') != NO_TRAFFIC_DOMAIN:
                refuse(f'joins ROS domain {kwargs.get("domain_id")}')
            return real_init(*args, **kwargs)

        monkeypatch.setattr(rclpy, 'init', init)
        monkeypatch.setattr(ProcessGroup, 'start',
                            lambda self, spec, *a, **k: refuse(f'starts {spec.name}'))
        if (os.environ.get('PYTEST_XDIST_WORKER')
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
