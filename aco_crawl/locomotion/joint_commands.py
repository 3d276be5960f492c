"""The check of a /joint_commands message before the world sees it (no ROS): names, lengths, finite positions.

The simulator applies a command only when :func:`command_problem` finds nothing:
then every name is a joint of ``icub.JOINTS`` and every position a finite number,
so ``World.set_targets`` can neither fail nor integrate a NaN.
"""
import math
from typing import Optional, Sequence, Tuple

from aco_crawl.locomotion import icub

#: The kinds of refusal, each throttled on its own by the simulator.
KINDS = ('length', 'unknown', 'nonfinite')
_KNOWN = frozenset(icub.JOINTS)


def command_problem(names: Sequence[str], positions: Sequence[float]) -> Optional[Tuple[str, str]]:
    """Return (kind, one-line reason) if a /joint_commands message cannot be applied, else None.

    Kinds: 'length' (names and positions differ in number), 'unknown' (joint names
    the iCub does not have, named in the reason), 'nonfinite' (a NaN or infinite
    position: never integrated).
    """
    if len(positions) != len(names):
        return 'length', f'{len(names)} names but {len(positions)} positions'
    unknown = sorted(set(names) - _KNOWN)
    if unknown:
        return 'unknown', f'unknown joint names {", ".join(map(repr, unknown))}'
    bad = [name for name, q in zip(names, positions) if not math.isfinite(q)]
    if bad:
        return 'nonfinite', f'non-finite positions for {", ".join(bad[:3])}{" ..." if len(bad) > 3 else ""}'
    return None
