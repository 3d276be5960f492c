"""The crawl's ground truth as diagnostic_msgs: a nested summary dict to and from KeyValue pairs.

``sim.ground_truth.GroundTruth.summary()`` is a dict of floats, lists and dicts
of them. :func:`flatten` turns it into (key, text) pairs with dotted keys
('stance_slip_median_mps.LA', 'limbs_down_share.0'), floats as their ``repr``
(round-trips exactly, 'inf' included); :func:`unflatten` rebuilds the dict (a
dict whose keys are all 0, 1, ... becomes a list). No rclpy context is needed.
"""
from typing import Any, Dict, List, Mapping, Sequence, Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

#: The simulator's status in the array, and the hardware it describes.
GROUND_TRUTH_NAME = 'simulator: crawl ground truth'
HARDWARE_ID = 'iCub (PyBullet)'


def flatten(summary: Mapping[str, Any], prefix: str = '') -> List[Tuple[str, str]]:
    """Return (dotted key, text) pairs of a nested dict of numbers, strings, lists and dicts, in order."""
    pairs = []
    for key, value in summary.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            pairs += flatten(value, f'{name}.')
        elif isinstance(value, (list, tuple)):
            pairs += flatten({str(i): v for i, v in enumerate(value)}, f'{name}.')
        else:
            pairs.append((name, _text(value)))
    return pairs


def unflatten(pairs: Sequence[Tuple[str, str]]) -> Dict[str, Any]:
    """Return the nested dict of :func:`flatten`'s pairs; texts become int, float or bool where they parse."""
    root: Dict[str, Any] = {}
    for key, text in pairs:
        *path, leaf = key.split('.')
        node = root
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = _value(text)
    return _lists(root)


def ground_truth_status(summary: Mapping[str, Any], fallen: bool) -> DiagnosticStatus:
    """Return the simulator's DiagnosticStatus of a ground-truth summary.

    The level is WARN when the robot has fallen or joint targets were clipped
    (``clipped_share`` > 0), OK otherwise; the values are the summary flattened
    and ``fallen``.
    """
    problems = []
    if fallen:
        problems.append('fallen')
    if summary.get('clipped_share', 0.0) > 0.0:
        problems.append(f"joint targets clipped ({summary['clipped_share']:.2%} of joint steps)")
    status = DiagnosticStatus(name=GROUND_TRUTH_NAME, hardware_id=HARDWARE_ID)
    status.level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
    status.message = '; '.join(problems) if problems else 'crawling'
    status.values = [KeyValue(key=k, value=v) for k, v in flatten({**summary, 'fallen': bool(fallen)})]
    return status


def ground_truth_array(summary: Mapping[str, Any], fallen: bool, stamp: Time) -> DiagnosticArray:
    """Return a DiagnosticArray stamped ``stamp`` holding :func:`ground_truth_status`."""
    array = DiagnosticArray(status=[ground_truth_status(summary, fallen)])
    array.header.stamp = stamp
    return array


def status_values(status: DiagnosticStatus) -> Dict[str, Any]:
    """Return the nested dict of a status's KeyValue pairs (:func:`unflatten`)."""
    return unflatten([(kv.key, kv.value) for kv in status.values])


def _text(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if hasattr(value, 'item'):              # a numpy scalar
        return _text(value.item())
    return str(value)


def _value(text: str) -> Any:
    if text in ('True', 'False'):
        return text == 'True'
    if text == 'None':
        return None
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return text


def _lists(node: Any) -> Any:
    if not isinstance(node, dict):
        return node
    node = {k: _lists(v) for k, v in node.items()}
    if node and all(k.isdigit() for k in node) and sorted(map(int, node)) == list(range(len(node))):
        return [node[str(i)] for i in range(len(node))]
    return node
