"""Simulator, recorder, identifier and player as separate processes over real DDS (localhost).

One flight (wind none, 4.5 s = 3 windows, simulator at rate 0 = flow-controlled as fast as the
subscribers acknowledge) is flown once for the module; small optimiser settings (population
20, iterations 20) because the point is the plumbing, not the accuracy.
"""
import json
import re

import numpy as np
import pytest

from reentry_id_ros.io import messages as m
from reentry_id_ros.core.estimation.identification import identify_window
from reentry_id_ros.core.windowing import contiguous_window_starts, window_seed
from reentry_id_ros.io.bag import BagReader, read_flight
from conftest import WORK_DEADLINE_S
from strict_reader import decode_bag

pytestmark = pytest.mark.ros

SEED = 3
WINDOWS = 3
DURATION = WINDOWS * 1.5
IDENTIFIER = dict(algorithm='lfpio', population=20, iterations=20, seed=SEED,
                  max_windows=WINDOWS, max_backlog=WINDOWS, wait_for_subscribers=1)
#: Loose bound on the fitness (15) of a window: without wind the truth scores ~1e-30 and a
#: random candidate's median is ~7e4; population 20 x 20 iterations reaches ~1-10.
FITNESS_THRESHOLD = 100.0
TELEMETRY = (m.STATES_TOPIC, m.CONTROLS_TOPIC, m.WIND_TOPIC, m.TRUTH_PARAMETERS_TOPIC)


def read_estimates(path):
    """Return {stamp_ns: (params, fitness, std)} of the estimates in a bag."""
    out = {}
    for _, _, _, msg in BagReader(path, topics=[m.ESTIMATED_PARAMETERS_TOPIC]):
        out[m.stamp_to_ns(msg.header.stamp)] = m.read_parameters(msg)
    return out


def offline_estimates(flight):
    """Identify the flight's windows in-process exactly as ``reentry-id identify`` does."""
    starts, _ = contiguous_window_starts(flight.time, 50, 50)
    out = {}
    for w, start in enumerate(starts[:WINDOWS]):
        window = slice(start, start + 50)
        estimate = identify_window(flight.time[window], flight.states[window],
                                   flight.inputs[window], algorithm='lfpio',
                                   seed=window_seed(SEED, flight.time[start]), index=w,
                                   population=20, iterations=20)
        out[m.time_to_ns(flight.time[start + 49])] = estimate
    return out


@pytest.fixture(scope='module')
def flight(module_launcher):
    """Fly once: recorder, identifier and simulator as three processes."""
    launch = module_launcher
    recorder = launch.start('recorder', output_dir=str(launch.work_dir), bag_name='flight',
                            flush_period=0.2)
    identifier = launch.start('identifier', **IDENTIFIER)
    simulator = launch.start('simulator', wind='none', seed=SEED, duration=DURATION, rate=0.0,
                             wait_for_subscribers=2, wait_for_wind_subscribers=1,
                             wait_timeout=60.0)
    assert simulator.wait(WORK_DEADLINE_S) == 0, simulator.log()
    assert identifier.wait(WORK_DEADLINE_S) == 0, identifier.log()
    assert recorder.stop() == 0, recorder.log()
    published = json.loads(re.search(r'published (\{.*\})', simulator.log()).group(1))
    return dict(bag=launch.work_dir / 'flight', published=published, recorder=recorder,
                identifier=identifier, simulator=simulator, launcher=launch)


def test_identifier_estimates_windows_with_low_fitness(flight):
    estimates = read_estimates(flight['bag'])
    assert len(estimates) == WINDOWS
    ends = sorted(estimates)
    np.testing.assert_array_equal(ends, [m.time_to_ns(1.47 + 1.5 * k) for k in range(WINDOWS)])
    for params, fitness, std in estimates.values():
        assert fitness < FITNESS_THRESHOLD
        assert params.shape == (16,) and std.shape == (16,)
    statuses = [m.status_fields(msg) for _, _, _, msg in
                BagReader(flight['bag'], topics=[m.STATUS_TOPIC])]
    assert [int(s['window']) for s in statuses] == list(range(WINDOWS))
    assert all(s['dropped_windows'] == '0' and s['rejected_samples'] == '0' for s in statuses)
    assert [float(s['fitness']) for s in statuses] == [estimates[e][1] for e in ends]


def test_bag_holds_exactly_the_published_messages(flight):
    reader = BagReader(flight['bag'], raw=True)
    stamps = {}
    for topic, _, log_ns, _ in reader:
        stamps.setdefault(topic, []).append(log_ns)
    assert reader.complete and reader.truncation is None
    published = flight['published']
    n = int(round(DURATION / 0.03)) + 1
    assert published[m.STATES_TOPIC] == n
    for topic in TELEMETRY:
        assert reader.message_counts[topic] == published[topic], topic
    # Every sample once, at its stamp: log time = header stamp = k * 30 ms.
    for topic in (m.STATES_TOPIC, m.CONTROLS_TOPIC, m.WIND_TOPIC):
        assert sorted(stamps[topic]) == [k * 30_000_000 for k in range(n)]
    recorder_log = flight['recorder'].log()
    assert '(all written)' in recorder_log
    counts = reader.metadata['reentry_id_recorder']
    assert json.loads(counts['received']) == json.loads(counts['written'])
    got, report = read_flight(flight['bag'])
    assert not report.truncated
    assert got.n_samples == n and report.samples == n
    # The folder as rosbag2 writes it, every message exact for a strict reader.
    assert sorted(p.name for p in flight['bag'].iterdir()) == ['flight_0.mcap', 'metadata.yaml']
    strict = decode_bag(flight['bag'])
    assert len(strict) == sum(reader.message_counts.values())
    assert got.truth_parameters is not None


def test_online_estimates_equal_offline_identification(flight):
    online = read_estimates(flight['bag'])
    flight_data, _ = read_flight(flight['bag'])
    offline = offline_estimates(flight_data)
    assert sorted(online) == sorted(offline)
    for end, estimate in offline.items():
        params, fitness, std = online[end]
        np.testing.assert_array_equal(params, estimate.parameters)
        assert fitness == estimate.fitness
        # Cramer-Rao bounds go through LAPACK's SVD, which may round differently in another
        # process; they are uncertainties, equal to 1e-6
        np.testing.assert_allclose(std, estimate.standard_errors, rtol=1e-6)


def test_replay_into_identifier_equals_offline(flight):
    launch = flight['launcher']
    recorder = launch.start('recorder', output_dir=str(launch.work_dir), bag_name='replay',
                            topics=[m.ESTIMATED_PARAMETERS_TOPIC, m.STATUS_TOPIC])
    identifier = launch.start('identifier', **IDENTIFIER)
    player = launch.start('player', bag=str(flight['bag']), rate=0.0, wait_for_subscribers=1,
                          wait_timeout=60.0)
    assert player.wait(WORK_DEADLINE_S) == 0, player.log()
    assert identifier.wait(30) == 0, identifier.log()
    assert recorder.stop() == 0, recorder.log()
    assert re.search(r'played: \d+ messages', player.log())
    assert '0 sync timeouts' in player.log()
    replayed = read_estimates(launch.work_dir / 'replay')
    assert len(decode_bag(launch.work_dir / 'replay')) == 2 * len(replayed)
    flight_data, _ = read_flight(flight['bag'])
    offline = offline_estimates(flight_data)
    assert sorted(replayed) == sorted(offline)
    for end, estimate in offline.items():
        params, fitness, _ = replayed[end]
        np.testing.assert_array_equal(params, estimate.parameters)
        assert fitness == estimate.fitness
