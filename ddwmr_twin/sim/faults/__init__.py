"""Faults and disturbances scheduled in a scenario, and the figures that show their effect
(docs/realism.md).

A scenario lists them as an array of tables; every fault has a ``type`` and a start time
``time_s`` [s] (applied at the first control tick at or after it), and some a
``duration_s`` [s] (absent: until the end of the run)::

    [[faults]]
    type = "payload"            # a mass rigidly added to the chassis
    time_s = 10.0
    mass_kg = 5.0
    offset_m = [0.1, 0.0, 0.05] # chassis frame: ahead of the axle, left, above the wheel centre

    [[faults]]
    type = "weak_motor"         # one motor driver delivers only a fraction of the voltage
    time_s = 10.0
    side = "right"
    voltage_factor = 0.6        # [0, 1]
    duration_s = 5.0            # optional

    [[faults]]
    type = "slip_patch"         # a low-friction patch of floor (MuJoCo only)
    center_m = [1.2, 0.3]
    size_m = [0.3, 0.6]         # side lengths along X, Y
    friction = 0.02
    time_s = 0.0                # optional: slippery from then on
    duration_s = 5.0            # optional

    [[faults]]
    type = "push"               # a horizontal force on the chassis (and a yaw torque)
    time_s = 10.0
    force_n = [0.0, 40.0]       # world frame [N], at the chassis centre of mass
    torque_nm = 0.0             # optional
    duration_s = 0.2

    [[faults]]
    type = "encoder_dropout"    # the wheel-speed reading freezes or reads 0
    time_s = 10.0
    duration_s = 0.5
    side = "both"               # "right" | "left" | "both"
    reading = "hold"            # "hold" (last value) | "zero"

Each fault logs an :class:`~ddwmr_twin.sim.result.Event` when it starts (kind = its type) and,
if it has a duration, when it ends (kind ``<type>_end``); a slip patch logs ``slip_patch``
each time a wheel enters it while it is slippery and ``slip_patch_exit`` when both wheels
have left it. :func:`fault_metrics` gives, per fault event, the peak tracking error after it
and the time to recover into a band.

One fault type per module, each a subclass of :class:`~ddwmr_twin.sim.faults.base.Fault`;
imports: the model, the plant interface and the result only.
"""

from ddwmr_twin.sim.faults.base import Fault
from ddwmr_twin.sim.faults.encoder_dropout import EncoderDropout
from ddwmr_twin.sim.faults.metrics import fault_metrics
from ddwmr_twin.sim.faults.payload import Payload
from ddwmr_twin.sim.faults.push import Push
from ddwmr_twin.sim.faults.schedule import FAULT_TYPES, FaultSchedule, faults_of, parse_table
from ddwmr_twin.sim.faults.slip_patch import SlipPatch
from ddwmr_twin.sim.faults.weak_motor import WeakMotor

__all__ = ["Payload", "WeakMotor", "SlipPatch", "Push", "EncoderDropout", "Fault",
           "FAULT_TYPES", "parse_table", "faults_of", "FaultSchedule", "fault_metrics"]
