"""
The chaos bench's faults and their order: a seeded, ROS-free schedule.

:func:`make_schedule` deals the faults in rounds: each round is every kind of :data:`KINDS`
once, Sw1 toggles twice (so that Sw1 is off for part of every round and the other faults meet
both modes), shuffled by the seed. A fault's details (which process, how long a stall, which
bad messages, which parameter value) are drawn from the same generator; the bad-message
variants and the parameter values of each kind are dealt from a shuffled cycle, so that a few
rounds use every one of them. One seed always gives the same schedule.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import random
from typing import Any

__all__ = [
    'BAD_INPUTS',
    'BAD_VARIANTS',
    'Fault',
    'INVALID_PARAMETERS',
    'KILL_TARGETS',
    'KINDS',
    'PROCESSES',
    'STALL_RANGE',
    'VALID_PARAMETERS',
    'make_schedule',
]

#: every kind of fault, in the order of the report
KINDS = ('kill', 'stall', 'bad_odometry', 'bad_velocity_reference', 'bad_reference', 'sw1',
         'reset', 'save_state', 'param_valid', 'param_invalid')
#: the kinds that publish bad messages, and the topic each publishes on
BAD_INPUTS = {'bad_odometry': 'odom', 'bad_velocity_reference': 'velocity_reference',
              'bad_reference': 'reference_trajectory'}
#: what a bad message of each kind can be: non-finite values, far stamps (0 and 1e6 s after
#: the latest odometry, otherwise valid), implausible values, malformed messages; and a
#: velocity reference beyond the command limits but plausible (``beyond_limits``: 1.5 times
#: max_linear_speed and max_angular_speed), which a controller must clip, not reject
BAD_VARIANTS = {
    'bad_odometry': ('nan', 'inf', 'stamp_zero', 'stamp_future', 'implausible', 'malformed'),
    'bad_velocity_reference': ('nan', 'inf', 'stamp_zero', 'stamp_future', 'implausible',
                               'beyond_limits'),
    'bad_reference': ('nan', 'inf', 'stamp_zero', 'stamp_future', 'malformed'),
}
#: the graph's processes
PROCESSES = ('pioneer_sim', 'reference_publisher', 'kinematic_controller', 'smnac_controller')
#: the processes a kill restarts (pioneer_sim is not killed: a new one would put the robot
#: back at its initial pose, a teleport, not a fault a real robot has)
KILL_TARGETS = ('smnac_controller', 'kinematic_controller', 'reference_publisher')
#: a stall (SIGSTOP .. SIGCONT) lasts this long (s)
STALL_RANGE = (0.5, 3.0)
#: runtime parameter changes that must be accepted (node, name, value); each is put back to
#: the configured value after a few seconds
VALID_PARAMETERS = (
    ('smnac_controller', 'lambda', [3.0, 3.0]),
    ('smnac_controller', 'eta', [0.015, 0.08]),
    ('smnac_controller', 'boundary_layer', [0.03, 0.12]),
    ('kinematic_controller', 'kx', 0.8),
)
#: runtime parameter changes that must be refused: non-finite or out of range
INVALID_PARAMETERS = (
    ('smnac_controller', 'lambda', [1e308, 4.0]),
    ('smnac_controller', 'lambda', [float('nan'), 4.0]),
    ('smnac_controller', 'eta', [-1.0, 0.1]),
    ('smnac_controller', 'boundary_layer', [0.0, 0.1]),
    ('smnac_controller', 'gamma', [float('inf'), 5.0, 5.0, 0.5, 0.5]),
)


@dataclass(frozen=True)
class Fault:
    """One fault of the schedule (only the fields of its kind matter)."""

    #: one of :data:`KINDS`
    kind: str
    #: wall seconds of quiet before it (the graph tracking)
    settle: float
    #: the process killed or stalled; the node whose parameter is set
    target: str = ''
    #: stall length (s); how long a parameter change stays before it is put back (s)
    seconds: float = 0.0
    #: bad messages: one variant of :data:`BAD_VARIANTS` per message, sent ``spacing`` apart
    messages: tuple[str, ...] = ()
    spacing: float = 0.0
    #: a parameter change: its name and value
    parameter: str = ''
    value: Any = None
    #: a Sw1 toggle: the state it puts Sw1 in
    sw1_on: bool = True
    #: position in the schedule
    index: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        """Return a one-line description."""
        k = self.kind
        if k == 'kill':
            return f'SIGKILL {self.target}, restart'
        if k == 'stall':
            return f'SIGSTOP {self.target} for {self.seconds:.2f} s'
        if k in BAD_INPUTS:
            return f'{len(self.messages)} bad {BAD_INPUTS[k]}: {", ".join(self.messages)}'
        if k == 'sw1':
            return f'Sw1 {"on" if self.sw1_on else "off"}'
        if k in ('param_valid', 'param_invalid'):
            return f'{self.target} {self.parameter}={self.value}'
        return k

    def to_dict(self) -> dict[str, Any]:
        """Return the fault as JSON-ready values (non-finite numbers as text)."""
        d = asdict(self)
        d['messages'] = list(self.messages)
        d['value'] = _json_value(self.value)
        return d


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and v != v:
        return 'nan'
    if isinstance(v, float) and v in (float('inf'), float('-inf')):
        return 'inf' if v > 0 else '-inf'
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    return v


class _Cycle:
    """Deal the items of a tuple in a shuffled order, reshuffled after each pass."""

    def __init__(self, items: tuple[Any, ...], rng: random.Random) -> None:
        self.items, self.rng, self.queue = items, rng, []  # type: ignore[var-annotated]

    def deal(self) -> Any:
        if not self.queue:
            self.queue = list(self.items)
            self.rng.shuffle(self.queue)
        return self.queue.pop()


def make_schedule(seed: int, count: int) -> list[Fault]:
    """
    Return the first ``count`` faults of the schedule of ``seed``.

    Sw1 starts on; the first Sw1 fault of the schedule puts it off, the next one on, and so
    on. A kill's target and a stall's target cycle through :data:`KILL_TARGETS` and
    :data:`PROCESSES`; a burst of bad messages is one message in half the cases (the single
    implausible sample) and 2-4 otherwise, 0.4-0.6 s apart.
    """
    if count < 0:
        raise ValueError(f'count must be >= 0, got {count}')
    rng = random.Random(int(seed))
    kills = _Cycle(KILL_TARGETS, rng)
    stalls = _Cycle(PROCESSES, rng)
    variants = {k: _Cycle(v, rng) for k, v in BAD_VARIANTS.items()}
    valid = _Cycle(VALID_PARAMETERS, rng)
    invalid = _Cycle(INVALID_PARAMETERS, rng)
    out: list[Fault] = []
    sw1_on = True
    deck: list[str] = []
    while len(out) < count:
        if not deck:
            deck = [*KINDS, 'sw1']
            rng.shuffle(deck)
        kind = deck.pop()
        settle = round(rng.uniform(1.0, 3.0), 3)
        i = len(out)
        if kind == 'kill':
            f = Fault(kind, settle, target=kills.deal(), index=i)
        elif kind == 'stall':
            f = Fault(kind, settle, target=stalls.deal(),
                      seconds=round(rng.uniform(*STALL_RANGE), 3), index=i)
        elif kind in BAD_INPUTS:
            n = 1 if rng.random() < 0.5 else rng.randint(2, 4)
            f = Fault(kind, settle, messages=tuple(variants[kind].deal() for _ in range(n)),
                      spacing=round(rng.uniform(0.4, 0.6), 3), index=i)
        elif kind == 'sw1':
            sw1_on = not sw1_on
            f = Fault(kind, settle, sw1_on=sw1_on, index=i)
        elif kind in ('param_valid', 'param_invalid'):
            node, name, value = (valid if kind == 'param_valid' else invalid).deal()
            f = Fault(kind, settle, target=node, parameter=name, value=value,
                      seconds=round(rng.uniform(2.0, 4.0), 3), index=i)
        else:
            f = Fault(kind, settle, target='smnac_controller', index=i)
        out.append(f)
    return out
