"""The FMG device model: 32 FSRs on a harness and an upper-arm band worn by MyoArm.

Signal path: ArmMotion -> body state (MuJoCo) -> muscle states (static optimisation) ->
button forces (tissue, strap) -> FlexiForce A301 / 150 kOhm divider / 10-bit ADC counts.
"""

from twin.fmg.device import FmgRecording, SimulatedFsrDevice
from twin.fmg.layout import N_FSR, attach_fmg_device, load_layout

__all__ = ["N_FSR", "FmgRecording", "SimulatedFsrDevice", "attach_fmg_device", "load_layout"]
