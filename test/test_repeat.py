"""aco_crawl.testing.repeat's comparison of two crossings, on made-up summaries and /odom tracks (no process)."""
from aco_crawl.testing.repeat import describe, differences

POSE = ((0.0, 0.0, 0.3), (0.0, 0.0, 0.0, 1.0))


def track(*times):
    return [((int(t), round((t - int(t)) * 1e9)), POSE) for t in times]


def states(n, step=0.025):
    return [k * step for k in range(n)]


SUMMARY = {'outcome': 'REACHED', 'sim_s': 1.0, 'replans': 0}


def test_two_same_crossings_have_no_difference():
    assert differences((SUMMARY, track(*states(41))), (dict(SUMMARY), track(*states(41)))) == []


def test_a_summary_figure_that_differs_is_named_with_both_values():
    assert differences((SUMMARY, track(0.0)), ({**SUMMARY, 'replans': 1}, track(0.0))) == ['replans: 0 != 1']


def test_tracks_of_other_lengths_say_where_each_begins_ends_and_misses_states():
    full, holey = track(*states(41)), track(*(states(41)[:10] + states(41)[19:]))
    assert differences((SUMMARY, full), (SUMMARY, holey)) == [
        '/odom: 41 != 32 states (0.000 to 1.000 s, no gap; 0.000 to 1.000 s, 1 gaps: 0.225-0.475)']
    longer = track(*states(50))
    assert describe(longer) == '0.000 to 1.225 s, no gap'
    assert describe([]) == 'no state'


def test_a_pose_that_differs_is_reported_at_its_stamp():
    moved = track(*states(3))
    moved[2] = (moved[2][0], ((0.1, 0.0, 0.3), POSE[1]))
    (difference,) = differences((SUMMARY, track(*states(3))), (SUMMARY, moved))
    assert difference.startswith('/odom at (0, 50000000): ')
