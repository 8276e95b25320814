"""One of the paper's claims beside what our runs show (:class:`Claim`), how a metric is printed in it
(:func:`fmt`), and which bag is which method's (:func:`method_bags`): shared by :mod:`auv_bringup.report_claims` and
:mod:`auv_bringup.report_claims_further`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

METHODS = ("los_pid", "los_smc", "mpc_smc")


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    verdict: str  # "reproduced", "partly", "not reproduced", "not evaluated"


def method_bags(names: Sequence[str]) -> dict[str, str]:
    """{method: bag name} from the stems: one ending in the method's name is preferred, else the first containing it."""
    result = {}
    for method in METHODS:
        candidates = [name for name in names if method in name]
        ending = [name for name in candidates if name.endswith(method)]
        if ending or candidates:
            result[method] = (ending or candidates)[0]
    return result


def fmt(value, digits: int = 3, unit: str = "") -> str:
    """A metric as the report prints it: — for none, yes/no, an int as it is, a float to ``digits`` digits."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value}{unit}"
    return f"{value:.{digits}g}{unit}"
