"""The device plug point: FSR frame sources (simulated, serial, file), the wire protocol,
the emulated device and the hardware-in-the-loop runner (docs/devices.md, docs/protocol.md).

Importing this package is light: the serial, emulator and HIL modules are imported from
their own modules (``twin.devices.serial_source`` ...), not re-exported here.
"""

from twin.devices.frames import ADC_MAX_COUNT, N_CHANNELS, SAMPLE_RATE_HZ, FrameStatus, FsrFrames

__all__ = ["ADC_MAX_COUNT", "N_CHANNELS", "SAMPLE_RATE_HZ", "FrameStatus", "FsrFrames"]
