"""The wire format: CRC variant, frame layout, encoding, link budget."""

import numpy as np
import pytest

from twin.devices import protocol
from twin.devices.protocol import (
    CRC_CHECK_VALUE,
    FRAME_LEN,
    PAYLOAD_LEN,
    SYNC,
    crc16,
    encode_frame,
    encode_frames,
    link_utilisation,
)


def _crc16_bitwise(data: bytes) -> int:
    """Reference CRC-16/CCITT-FALSE, bit by bit (poly 0x1021, init 0xFFFF)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def test_crc_check_value_is_ccitt_false():
    assert crc16(b"123456789") == CRC_CHECK_VALUE == 0x29B1
    assert _crc16_bitwise(b"123456789") == 0x29B1


def test_crc_matches_bitwise_reference_on_random_data():
    rng = np.random.default_rng(0)
    for n in (0, 1, 2, 73, 200):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert crc16(data) == _crc16_bitwise(data)


def test_frame_layout_fields_and_crc():
    counts = np.arange(32, dtype=np.uint16) * 33
    raw = encode_frame(0x01020304, 0xAABBCCDD, counts)
    assert len(raw) == FRAME_LEN == 77
    assert raw[:2] == SYNC == b"\xa5\x5a"
    assert raw[2] == PAYLOAD_LEN == 72
    assert raw[3:7] == bytes([4, 3, 2, 1])  # little-endian seq
    assert raw[7:11] == bytes([0xDD, 0xCC, 0xBB, 0xAA])
    assert np.array_equal(np.frombuffer(raw[11:75], "<u2"), counts)
    assert int.from_bytes(raw[75:77], "little") == _crc16_bitwise(raw[2:75])


def test_encode_frames_matches_single_frames_and_wraps_seq():
    rng = np.random.default_rng(1)
    counts = rng.integers(0, 1024, (5, 32))
    seq = np.array([2**32 - 2, 2**32 - 1, 2**32, 2**32 + 1, 7])
    t_us = np.arange(5) * 10_000
    batch = encode_frames(seq, t_us, counts).tobytes()
    singles = b"".join(
        encode_frame(int(s), int(t), c) for s, t, c in zip(seq, t_us, counts, strict=True)
    )
    assert batch == singles
    assert encode_frames(seq, t_us, counts)["seq"].tolist() == [2**32 - 2, 2**32 - 1, 0, 1, 7]


def test_encode_rejects_bad_shapes_and_values():
    with pytest.raises(ValueError, match="shape"):
        encode_frames(np.arange(2), np.arange(2), np.zeros((2, 31)))
    with pytest.raises(ValueError, match="uint16"):
        encode_frames(np.arange(1), np.arange(1), np.full((1, 32), 70_000))


def test_link_budget_at_115200_has_margin():
    util = link_utilisation()
    assert util == pytest.approx(100 * 77 * 10 / 115200)
    assert 0.6 < util < 0.7  # 66.8 %: a third of the line is spare
    assert protocol.BAUD_RATE == 115200
