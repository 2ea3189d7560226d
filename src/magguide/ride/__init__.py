"""Travel and ride comfort: the jerk-limited run (:mod:`.travel`), the rails
(:mod:`.rails`), the linear motors' normal force (:mod:`.motor`), the ISO 2631-1
metrics (:mod:`.comfort`), the roller-guide baseline (:mod:`.rollerguide`) and the
travel simulation with the magnetic-against-roller comparison (:mod:`.compare`:
:func:`simulate_travel`, :func:`compare_ride`).
"""

from __future__ import annotations

from .._lazy import lazy_attributes

_LAZY = {
    name: "compare"
    for name in (
        "CONTROLLERS",
        "MagneticController",
        "SENSING",
        "SETTLE_TIME",
        "RideComparison",
        "TravelInputs",
        "TravelRun",
        "compare_ride",
        "magnetic_controller",
        "simulate_roller_travel",
        "simulate_travel",
        "start_pose",
        "travel_params",
    )
}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
